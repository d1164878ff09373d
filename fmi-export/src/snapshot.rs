//! FMU state: a complete copy of an instance's simulation state, and its portable byte format.
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `FMI2SNAP` |
//! | 4 | format version of this layout ([`FORMAT_VERSION`]) |
//! | 4 + n | model identifier (length, UTF-8) |
//! | 4 + n | GUID of the interface (length, UTF-8) |
//! | 4 | the model's own state version (`Model::STATE_VERSION`) |
//! | 8 + n | payload (length, postcard encoding of [`Snapshot`]) |
//! | 8 | FNV-1a 64 checksum of everything before it |
//!
//! Reading checks every field and reports what does not fit, so truncated, corrupted or foreign
//! bytes give an error, never a crash or a silently wrong state.

use serde::{Deserialize, Serialize};

use crate::fsm::State;
use crate::model::Model;
use crate::values::Values;

pub const MAGIC: &[u8; 8] = b"FMI2SNAP";
pub const FORMAT_VERSION: u32 = 1;

/// Everything `fmi2SetFMUstate` restores.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "M: Model")]
pub struct Snapshot<M: Model> {
    pub(crate) state: State,
    pub(crate) time: f64,
    pub(crate) start_time: f64,
    pub(crate) stop_time: Option<f64>,
    pub(crate) values: Values,
    pub(crate) dirty: bool,
    pub(crate) model: M,
}

/// Why serialized bytes were refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SnapshotError {
    #[error("the serialized FMU state is truncated (needs more than {0} bytes)")]
    Truncated(usize),
    #[error("the bytes are not a serialized FMU state of this exporter (wrong magic)")]
    Magic,
    #[error(
        "the serialized FMU state has format version {found}; this FMU reads version {expected}"
    )]
    FormatVersion { found: u32, expected: u32 },
    #[error("the serialized FMU state belongs to model `{found}`, not `{expected}`")]
    Model { found: String, expected: String },
    #[error("the serialized FMU state was written for interface {found}, this FMU is {expected}")]
    Guid { found: String, expected: String },
    #[error("the serialized FMU state has model state version {found}; this FMU reads {expected}")]
    StateVersion { found: u32, expected: u32 },
    #[error("the serialized FMU state is corrupted (checksum mismatch)")]
    Checksum,
    #[error("the serialized FMU state has {0} bytes after its end")]
    Trailing(usize),
    #[error("the serialized FMU state does not decode: {0}")]
    Payload(String),
    /// The model's built part (a controller, a plant) refused what the state saved of it.
    #[error("the serialized FMU state is refused: its saved model does not rebuild: {0}")]
    Rebuild(String),
    #[error("the serialized FMU state does not match this model's variables")]
    Shape,
}

pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Writes a snapshot in the format above.
pub fn serialize<M: Model>(
    snapshot: &Snapshot<M>,
    model_identifier: &str,
    guid: &str,
) -> Result<Vec<u8>, SnapshotError> {
    let payload =
        postcard::to_stdvec(snapshot).map_err(|e| SnapshotError::Payload(e.to_string()))?;
    let mut out = Vec::with_capacity(payload.len() + 128);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    for text in [model_identifier, guid] {
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(text.as_bytes());
    }
    out.extend_from_slice(&M::STATE_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let checksum = fnv1a(&out);
    out.extend_from_slice(&checksum.to_le_bytes());
    Ok(out)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], SnapshotError> {
        let end = self
            .at
            .checked_add(n)
            .ok_or(SnapshotError::Truncated(usize::MAX))?;
        let slice = self
            .bytes
            .get(self.at..end)
            .ok_or(SnapshotError::Truncated(end))?;
        self.at = end;
        Ok(slice)
    }

    fn u32(&mut self) -> Result<u32, SnapshotError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    fn u64(&mut self) -> Result<u64, SnapshotError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    fn text(&mut self) -> Result<String, SnapshotError> {
        let len = self.u32()? as usize;
        Ok(String::from_utf8_lossy(self.take(len)?).into_owned())
    }
}

/// Reads a snapshot written by [`serialize`] for the same model and interface.
pub fn deserialize<M: Model>(
    bytes: &[u8],
    model_identifier: &str,
    guid: &str,
    expected_shape: &Values,
) -> Result<Snapshot<M>, SnapshotError> {
    let mut reader = Reader { bytes, at: 0 };
    if reader.take(MAGIC.len())? != MAGIC {
        return Err(SnapshotError::Magic);
    }
    let format = reader.u32()?;
    if format != FORMAT_VERSION {
        return Err(SnapshotError::FormatVersion {
            found: format,
            expected: FORMAT_VERSION,
        });
    }
    let model = reader.text()?;
    if model != model_identifier {
        return Err(SnapshotError::Model {
            found: model,
            expected: model_identifier.into(),
        });
    }
    let found_guid = reader.text()?;
    if found_guid != guid {
        return Err(SnapshotError::Guid {
            found: found_guid,
            expected: guid.into(),
        });
    }
    let version = reader.u32()?;
    if version != M::STATE_VERSION {
        return Err(SnapshotError::StateVersion {
            found: version,
            expected: M::STATE_VERSION,
        });
    }
    let len = usize::try_from(reader.u64()?).map_err(|_| SnapshotError::Truncated(usize::MAX))?;
    let payload = reader.take(len)?;
    let body_end = reader.at;
    let checksum = reader.u64()?;
    if checksum != fnv1a(&bytes[..body_end]) {
        return Err(SnapshotError::Checksum);
    }
    if reader.at != bytes.len() {
        return Err(SnapshotError::Trailing(bytes.len() - reader.at));
    }
    crate::built::take_rebuild_refusal(); // none left over from an earlier decoding
    let snapshot: Snapshot<M> =
        postcard::from_bytes(payload).map_err(|e| match crate::built::take_rebuild_refusal() {
            Some(why) => SnapshotError::Rebuild(why),
            None => SnapshotError::Payload(e.to_string()),
        })?;
    if !snapshot.values.same_shape(expected_shape) {
        return Err(SnapshotError::Shape);
    }
    Ok(snapshot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_model::Integrator;

    fn snapshot() -> Snapshot<Integrator> {
        Snapshot {
            state: State::StepComplete,
            time: 0.25,
            start_time: 0.0,
            stop_time: Some(1.0),
            values: Values {
                real: vec![2.0, 0.5, 1.5],
                integer: vec![],
                boolean: vec![],
            },
            dirty: false,
            model: Integrator { x: 0.5 },
        }
    }

    fn shape() -> Values {
        snapshot().values
    }

    #[test]
    fn round_trip_is_exact() {
        let bytes = serialize(&snapshot(), "Integrator", "{g}").unwrap();
        let back: Snapshot<Integrator> =
            deserialize(&bytes, "Integrator", "{g}", &shape()).unwrap();
        assert_eq!(back.time.to_bits(), 0.25f64.to_bits());
        assert_eq!(back.values, snapshot().values);
        assert_eq!(back.model.x, 0.5);
        assert_eq!(back.state, State::StepComplete);
        assert_eq!(&bytes[..8], MAGIC);
    }

    #[test]
    fn every_header_field_is_checked() {
        let bytes = serialize(&snapshot(), "Integrator", "{g}").unwrap();
        let read =
            |b: &[u8]| deserialize::<Integrator>(b, "Integrator", "{g}", &shape()).map(|_| ());
        for cut in [0, 7, 11, 20, bytes.len() - 1] {
            assert!(
                matches!(read(&bytes[..cut]), Err(SnapshotError::Truncated(_))),
                "cut {cut}"
            );
        }
        let mut b = bytes.clone();
        b[8] = 9;
        assert!(matches!(
            read(&b),
            Err(SnapshotError::FormatVersion { found: 9, .. })
        ));
        let mut b = bytes.clone();
        b[16] = b'X';
        assert!(matches!(read(&b), Err(SnapshotError::Model { .. })));
        assert!(matches!(
            deserialize::<Integrator>(&bytes, "Integrator", "{other}", &shape()),
            Err(SnapshotError::Guid { .. })
        ));
        let mut b = bytes.clone();
        let at = b.len() - 10;
        b[at] ^= 1;
        assert_eq!(read(&b), Err(SnapshotError::Checksum));
        let mut b = bytes.clone();
        b.push(0);
        assert_eq!(read(&b), Err(SnapshotError::Trailing(1)));
        let other_shape = Values {
            real: vec![0.0; 4],
            integer: vec![],
            boolean: vec![],
        };
        assert_eq!(
            deserialize::<Integrator>(&bytes, "Integrator", "{g}", &other_shape).map(|_| ()),
            Err(SnapshotError::Shape)
        );
    }
}
