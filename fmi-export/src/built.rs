//! The part of a model that exists only once it is initialized (a controller, a plant), and how
//! an FMU state saves it: as what it was built from plus its state, so that restoring rebuilds it
//! (validating again) and then restores the state bit for bit.

use serde::de::{DeserializeOwned, Deserializer, Error as _};
use serde::{Deserialize, Serialize, Serializer};

use crate::error::ModelError;

/// How a model's initialized part is saved and rebuilt. Implemented by the model type (so that a
/// model crate can name a part from another crate): `controller: Built<MyFmu>`.
pub trait Rebuild {
    /// The part built at initialization.
    type Part;
    /// What an FMU state stores of it (typically its parameters and its state).
    type Saved: Serialize + DeserializeOwned;

    /// What an FMU state stores of `part`.
    fn save(part: &Self::Part) -> Self::Saved;

    /// Rebuilds the part from what was saved (re-validating it); `Err` rejects the FMU state.
    fn rebuild(saved: Self::Saved) -> Result<Self::Part, ModelError>;
}

/// Implements [`Rebuild`] for a model whose part is saved as what it was built from plus its
/// state, the usual case for a controller: `save` stores `(part.params().clone(),
/// part.state().clone())` and `rebuild` calls `Part::restored(params, &state)` (which must build
/// and validate again, then restore the state bit for bit), its error mapped to a
/// [`ModelError`] by `map_error`.
///
/// ```ignore
/// fmi_export::rebuild_from_params_and_state!(DafcFmu, Dafc, (DafcParams, DafcState), ModelError::model);
/// ```
#[macro_export]
macro_rules! rebuild_from_params_and_state {
    ($model:ty, $part:ty, ($params:ty, $state:ty), $map_error:expr) => {
        impl $crate::Rebuild for $model {
            type Part = $part;
            type Saved = ($params, $state);

            fn save(part: &$part) -> Self::Saved {
                (part.params().clone(), part.state().clone())
            }

            fn rebuild((params, state): Self::Saved) -> Result<$part, $crate::ModelError> {
                <$part>::restored(params, &state).map_err($map_error)
            }
        }
    };
}

/// A model's initialized part: none before [`Model::initialize`](crate::Model::initialize).
/// Serializes as `Option<R::Saved>`.
pub struct Built<R: Rebuild>(Option<R::Part>);

impl<R: Rebuild> Built<R> {
    /// Not built yet.
    pub fn none() -> Self {
        Built(None)
    }

    /// Replaces the part (at initialization).
    pub fn set(&mut self, part: R::Part) {
        self.0 = Some(part);
    }

    /// The part, or [`ModelError::NotInitialized`].
    pub fn get(&self) -> Result<&R::Part, ModelError> {
        self.0.as_ref().ok_or(ModelError::NotInitialized)
    }

    /// The part, mutably, or [`ModelError::NotInitialized`].
    pub fn get_mut(&mut self) -> Result<&mut R::Part, ModelError> {
        self.0.as_mut().ok_or(ModelError::NotInitialized)
    }

    /// The part, if built.
    pub fn as_ref(&self) -> Option<&R::Part> {
        self.0.as_ref()
    }

    /// Checks a restored part against the instance state it came with (for
    /// [`Model::check_restored`](crate::Model::check_restored)): none before initialization, one
    /// after, and then `matches` the part that `rebuild` builds from the restored parameter values.
    pub fn check_restored(
        &self,
        initialized: bool,
        rebuild: impl FnOnce() -> Result<Built<R>, ModelError>,
        matches: impl FnOnce(&R::Part, &R::Part) -> bool,
    ) -> Result<(), ModelError> {
        let refuse = |why: &str| Err(ModelError::invalid(why));
        match (self.0.as_ref(), initialized) {
            (None, false) => Ok(()),
            (None, true) => refuse("it is initialized but holds no built part"),
            (Some(_), false) => refuse("it is not initialized but holds a built part"),
            (Some(restored), true) => {
                let built = rebuild()?;
                if matches(restored, built.get()?) {
                    Ok(())
                } else {
                    refuse("its built part does not match its parameter values (a crafted state?)")
                }
            }
        }
    }
}

impl<R: Rebuild> Default for Built<R> {
    fn default() -> Self {
        Built(None)
    }
}

impl<R: Rebuild> Clone for Built<R>
where
    R::Part: Clone,
{
    fn clone(&self) -> Self {
        Built(self.0.clone())
    }
}

impl<R: Rebuild> std::fmt::Debug for Built<R>
where
    R::Part: std::fmt::Debug,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Built").field(&self.0).finish()
    }
}

impl<R: Rebuild> Serialize for Built<R> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.as_ref().map(R::save).serialize(serializer)
    }
}

impl<'de, R: Rebuild> Deserialize<'de> for Built<R> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        match Option::<R::Saved>::deserialize(deserializer)? {
            Some(saved) => R::rebuild(saved).map(|p| Built(Some(p))).map_err(|why| {
                let why = why.to_string();
                REBUILD_REFUSAL.with(|r| *r.borrow_mut() = Some(why.clone()));
                D::Error::custom(why)
            }),
            None => Ok(Built(None)),
        }
    }
}

thread_local! {
    /// Why [`Rebuild::rebuild`] last refused a part while an FMU state was decoded on this
    /// thread. The decoder's error type (postcard's) keeps no message of its own, so
    /// [`crate::snapshot::deserialize`] reads the reason back from here to report it.
    static REBUILD_REFUSAL: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// Takes the reason recorded by the last refused rebuild on this thread, if any.
pub(crate) fn take_rebuild_refusal() -> Option<String> {
    REBUILD_REFUSAL.with(|r| r.borrow_mut().take())
}

/// [`Model::new`](crate::Model::new) and [`Model::check_restored`](crate::Model::check_restored)
/// for a controller FMU whose state is a `layout` (from the model's `declare(config).0`) and a
/// `controller: Built<_>` part with `n_joints()` and `params()`: a new model has this FMU's
/// layout and no controller; a restored one must have this FMU's layout, and the controller the
/// restored parameter values build. Use inside `impl Model for ...`.
#[macro_export]
macro_rules! controller_model_state {
    () => {
        fn new(config: &Self::Config) -> Self {
            Self {
                layout: declare(config).0,
                controller: $crate::Built::none(),
            }
        }

        fn check_restored(
            &self,
            config: &Self::Config,
            values: &$crate::Values,
            initialized: bool,
        ) -> Result<(), $crate::ModelError> {
            if self.layout != declare(config).0 {
                return Err($crate::ModelError::invalid(
                    "its controller layout does not match this FMU's variables",
                ));
            }
            let rebuild = || {
                let mut probe = <Self as $crate::Model>::new(config);
                $crate::Model::initialize(&mut probe, &mut values.clone(), 0.0)?;
                Ok(probe.controller)
            };
            self.controller
                .check_restored(initialized, rebuild, |restored, built| {
                    restored.n_joints() == self.layout.joints && restored.params() == built.params()
                })
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A part that must stay positive; saved as its value.
    struct Positive;

    impl Rebuild for Positive {
        type Part = f64;
        type Saved = f64;
        fn save(part: &f64) -> f64 {
            *part
        }
        fn rebuild(saved: f64) -> Result<f64, ModelError> {
            if saved > 0.0 {
                Ok(saved)
            } else {
                Err(ModelError::invalid(format!("{saved} is not positive")))
            }
        }
    }

    #[test]
    fn saves_rebuilds_and_rejects_what_does_not_rebuild() {
        let mut built = Built::<Positive>::none();
        assert!(matches!(built.get(), Err(ModelError::NotInitialized)));
        let bytes = postcard::to_stdvec(&built).unwrap();
        assert!(
            postcard::from_bytes::<Built<Positive>>(&bytes)
                .unwrap()
                .as_ref()
                .is_none()
        );
        built.set(2.5);
        let bytes = postcard::to_stdvec(&built).unwrap();
        let back: Built<Positive> = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back.get().unwrap(), &2.5);
        let bad = postcard::to_stdvec(&Some(-1.0f64)).unwrap();
        assert!(postcard::from_bytes::<Built<Positive>>(&bad).is_err());
        // postcard's error drops the reason; it is kept for the FMU state's decoder, once.
        assert_eq!(
            take_rebuild_refusal().as_deref(),
            Some("-1 is not positive")
        );
        assert_eq!(take_rebuild_refusal(), None);
        postcard::from_bytes::<Built<Positive>>(&bytes).unwrap();
        assert_eq!(take_rebuild_refusal(), None);
    }
}
