//! SI definitions of the unit names the models use (`UnitDefinitions`, FMI 2.0 §2.2.2).
//!
//! A unit name is a product of symbols joined by `.`, with an optional `/` and a denominator of the
//! same form; a symbol may carry an integer exponent (`kg.m2`, `m/s2`, `N.m.s/rad`). `1` is the
//! dimensionless unit.
//!
//! A unit whose numerator is `rad` (an angle, an angular velocity or acceleration) also gets a
//! display unit in degrees (`deg`, `deg/s`, `deg/s2`), so a tool shows joint angles as a user reads
//! them; the values the FMU exchanges stay in radians.

/// Exponents of the SI base units (and `rad`, which FMI lists as a base unit of its own).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
}

impl BaseUnit {
    const fn new(kg: i32, m: i32, s: i32, a: i32, rad: i32) -> Self {
        BaseUnit {
            kg,
            m,
            s,
            a,
            k: 0,
            mol: 0,
            cd: 0,
            rad,
        }
    }

    fn scaled(self, power: i32) -> Self {
        BaseUnit {
            kg: self.kg * power,
            m: self.m * power,
            s: self.s * power,
            a: self.a * power,
            k: self.k * power,
            mol: self.mol * power,
            cd: self.cd * power,
            rad: self.rad * power,
        }
    }

    fn plus(self, other: Self) -> Self {
        BaseUnit {
            kg: self.kg + other.kg,
            m: self.m + other.m,
            s: self.s + other.s,
            a: self.a + other.a,
            k: self.k + other.k,
            mol: self.mol + other.mol,
            cd: self.cd + other.cd,
            rad: self.rad + other.rad,
        }
    }
}

fn symbol(name: &str) -> Option<BaseUnit> {
    Some(match name {
        "1" => BaseUnit::default(),
        "kg" => BaseUnit::new(1, 0, 0, 0, 0),
        "m" => BaseUnit::new(0, 1, 0, 0, 0),
        "s" => BaseUnit::new(0, 0, 1, 0, 0),
        "A" => BaseUnit::new(0, 0, 0, 1, 0),
        "rad" => BaseUnit::new(0, 0, 0, 0, 1),
        "N" => BaseUnit::new(1, 1, -2, 0, 0),
        "J" => BaseUnit::new(1, 2, -2, 0, 0),
        "W" => BaseUnit::new(1, 2, -3, 0, 0),
        "V" => BaseUnit::new(1, 2, -3, -1, 0),
        "Ohm" => BaseUnit::new(1, 2, -3, -2, 0),
        "H" => BaseUnit::new(1, 2, -2, -2, 0),
        _ => return None,
    })
}

fn product(text: &str) -> Option<BaseUnit> {
    let mut total = BaseUnit::default();
    for factor in text.split('.') {
        let digits = factor.trim_start_matches(|c: char| c.is_ascii_alphabetic());
        let letters = &factor[..factor.len() - digits.len()];
        let (name, power) = if letters.is_empty() {
            (factor, 1)
        } else if digits.is_empty() {
            (letters, 1)
        } else {
            (letters, digits.parse().ok()?)
        };
        total = total.plus(symbol(name)?.scaled(power));
    }
    Some(total)
}

/// The SI definition of a unit name, or `None` for a name this crate cannot define. The grammar
/// is Modelica's (Modelica Language Specification, section 19.1): `numerator/denominator`, where
/// the denominator is one factor (`m/s2`) or a parenthesised product (`N.m/(rad.s)`); `N.m/rad.s`
/// is not a unit.
pub fn base_unit(name: &str) -> Option<BaseUnit> {
    match name.split_once('/') {
        Some((numerator, denominator)) => {
            let denominator = match denominator.strip_prefix('(') {
                Some(inner) => inner.strip_suffix(')')?,
                None if denominator.contains('.') => return None,
                None => denominator,
            };
            Some(product(numerator)?.plus(product(denominator)?.scaled(-1)))
        }
        None => product(name),
    }
}

/// A `DisplayUnit` of a unit (FMI 2.0 §2.2.2, FMI 3.0 §2.4.3): value in the display unit =
/// `factor` × value in the unit.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
}

/// Degrees per radian.
const DEGREES_PER_RADIAN: f64 = 180.0 / std::f64::consts::PI;

/// The display unit of a unit name, or `None` where the unit is shown as it is: a unit whose
/// numerator is `rad` is shown in degrees (`rad` → `deg`, `rad/s` → `deg/s`, `rad/s2` → `deg/s2`).
/// `None` as well for a name that is not a unit.
pub fn display_unit(name: &str) -> Option<DisplayUnit> {
    base_unit(name)?;
    let rest = name.strip_prefix("rad")?;
    (rest.is_empty() || rest.starts_with('/')).then(|| DisplayUnit {
        name: format!("deg{rest}"),
        factor: DEGREES_PER_RADIAN,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_units_reduce_to_si() {
        assert_eq!(base_unit("N.m"), Some(BaseUnit::new(1, 2, -2, 0, 0)));
        assert_eq!(base_unit("kg.m2"), Some(BaseUnit::new(1, 2, 0, 0, 0)));
        assert_eq!(base_unit("m/s2"), Some(BaseUnit::new(0, 1, -2, 0, 0)));
        assert_eq!(base_unit("N.m.s/rad"), Some(BaseUnit::new(1, 2, -1, 0, -1)));
        assert_eq!(base_unit("V.s/rad"), Some(BaseUnit::new(1, 2, -2, -1, -1)));
        assert_eq!(base_unit("1/s"), Some(BaseUnit::new(0, 0, -1, 0, 0)));
        assert_eq!(base_unit("1"), Some(BaseUnit::default()));
        assert_eq!(
            base_unit("N.m/(rad.s)"),
            Some(BaseUnit::new(1, 2, -3, 0, -1))
        );
        assert_eq!(base_unit("N/(m.s)"), Some(BaseUnit::new(1, 0, -3, 0, 0)));
    }

    #[test]
    fn angles_and_their_rates_are_shown_in_degrees() {
        let deg = |name: &str| {
            Some(DisplayUnit {
                name: name.into(),
                factor: 57.29577951308232,
            })
        };
        assert_eq!(display_unit("rad"), deg("deg"));
        assert_eq!(display_unit("rad/s"), deg("deg/s"));
        assert_eq!(display_unit("rad/s2"), deg("deg/s2"));
        // Per radian is not an angle; `rad2` is not a rate of an angle; nor are other units.
        for name in [
            "N.m/rad",
            "N.m.s/rad",
            "rad2",
            "m",
            "1",
            "rad.s",
            "rad/",
            "radx",
        ] {
            assert_eq!(display_unit(name), None, "{name}");
        }
    }

    #[test]
    fn unknown_symbols_are_rejected() {
        assert_eq!(base_unit("furlong"), None);
        assert_eq!(base_unit("m/"), None);
        assert_eq!(base_unit("kgx2"), None);
        // Modelica's grammar: the denominator is one factor or a parenthesised product.
        assert_eq!(base_unit("N.m/rad.s"), None);
        assert_eq!(base_unit("N/(m.s"), None);
    }
}
