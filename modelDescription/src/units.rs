//! SI definitions of the unit names the models use (`UnitDefinitions`, FMI 2.0 §2.2.2).
//!
//! A unit name is a product of symbols joined by `.`, with an optional `/` and a denominator of the
//! same form; a symbol may carry an integer exponent (`kg.m2`, `m/s2`, `N.m.s/rad`). `1` is the
//! dimensionless unit.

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
    fn unknown_symbols_are_rejected() {
        assert_eq!(base_unit("furlong"), None);
        assert_eq!(base_unit("m/"), None);
        assert_eq!(base_unit("kgx2"), None);
        // Modelica's grammar: the denominator is one factor or a parenthesised product.
        assert_eq!(base_unit("N.m/rad.s"), None);
        assert_eq!(base_unit("N/(m.s"), None);
    }
}
