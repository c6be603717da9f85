//! The file as written: serde structs that mirror the TOML one to one, with the position of
//! every value the validator may need to blame. Only syntax and types are checked here;
//! `deny_unknown_fields` everywhere so a misspelt key is an error rather than ignored.

use std::fmt;
use std::marker::PhantomData;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use toml::Spanned;

pub(super) type S<T> = Spanned<T>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFile {
    // Required keys are optional here so that a missing one is reported without a position:
    // toml would blame the whole document, i.e. line 1, column 1, which misleads.
    pub version: Option<S<i64>>,
    pub name: Option<S<String>>,
    #[serde(default)]
    pub description: Option<S<String>>,
    pub agents: Option<S<Vec<S<String>>>>,
    #[serde(default)]
    pub resources: Option<S<Vec<S<String>>>>,
    #[serde(default)]
    pub defaults: Option<RawDefaults>,
    #[serde(default)]
    pub task: Vec<S<RawTask>>,
    #[serde(default)]
    pub block: Vec<S<RawBlock>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDefaults {
    #[serde(default)]
    pub resources: Option<RawResources>,
}

/// `{ preparation = [...], execution = [...], completion = [...] }`, each key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawResources {
    pub preparation: Option<Vec<S<String>>>,
    pub execution: Option<Vec<S<String>>>,
    pub completion: Option<Vec<S<String>>>,
}

impl RawResources {
    /// Per phase, in [`crate::task::Phase::index`] order.
    pub fn phases(&self) -> [Option<&Vec<S<String>>>; 3] {
        [
            self.preparation.as_ref(),
            self.execution.as_ref(),
            self.completion.as_ref(),
        ]
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTask {
    pub id: S<String>,
    pub agents: S<Vec<S<String>>>,
    #[serde(default)]
    pub after: Vec<S<String>>,
    #[serde(default)]
    pub block: Option<S<String>>,
    #[serde(default)]
    pub resources: Option<RawResources>,
    #[serde(default)]
    pub reject: Option<FileOrderMap<S<f64>>>,
    #[serde(default)]
    pub duration: Option<FileOrderMap<RawAgentDuration>>,
}

/// `[task.duration.<agent>]`. Phases are optional here so a missing one gets a message
/// naming the task, the agent and the phase.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAgentDuration {
    pub preparation: Option<S<RawDuration>>,
    pub execution: Option<S<RawDuration>>,
    pub completion: Option<S<RawDuration>>,
}

impl RawAgentDuration {
    pub fn phases(&self) -> [Option<&S<RawDuration>>; 3] {
        [
            self.preparation.as_ref(),
            self.execution.as_ref(),
            self.completion.as_ref(),
        ]
    }
}

/// A phase duration: a plain number or an array of modes.
#[derive(Debug)]
pub(super) enum RawDuration {
    Fixed(f64),
    Modes(Vec<S<RawMode>>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMode {
    pub mean: S<f64>,
    pub std: S<f64>,
    pub weight: S<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBlock {
    pub id: S<String>,
    pub shape: S<String>,
    pub size: S<Vec<S<f64>>>,
    pub color: S<String>,
    pub start: S<Vec<S<f64>>>,
    pub goal: S<Vec<S<f64>>>,
}

// A hand-written visitor instead of `#[serde(untagged)]`: untagged enums swallow the inner
// error and its position ("data did not match any variant"), this one keeps both.
impl<'de> Deserialize<'de> for RawDuration {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct DurationVisitor;

        impl<'de> Visitor<'de> for DurationVisitor {
            type Value = RawDuration;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number of seconds or an array of { mean, std, weight } modes")
            }

            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawDuration, E> {
                Ok(RawDuration::Fixed(v))
            }

            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawDuration, E> {
                // Integers are accepted where seconds are expected (`preparation = 4`).
                Ok(RawDuration::Fixed(v as f64))
            }

            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawDuration, E> {
                Ok(RawDuration::Fixed(v as f64))
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawDuration, A::Error> {
                let mut modes = Vec::new();
                while let Some(mode) = seq.next_element::<S<RawMode>>()? {
                    modes.push(mode);
                }
                Ok(RawDuration::Modes(modes))
            }
        }

        deserializer.deserialize_any(DurationVisitor)
    }
}

/// A TOML table with arbitrary keys (agent names), kept in file order with key positions.
/// The `toml` crate hands tables over sorted by key; sorting back by key position restores
/// the order the user wrote, so "the first problem" means the first one in the file.
#[derive(Debug)]
pub(super) struct FileOrderMap<V>(pub Vec<(S<String>, V)>);

impl<'de, V: Deserialize<'de>> Deserialize<'de> for FileOrderMap<V> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MapVisitor<V>(PhantomData<V>);

        impl<'de, V: Deserialize<'de>> Visitor<'de> for MapVisitor<V> {
            type Value = FileOrderMap<V>;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table keyed by agent name")
            }

            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<FileOrderMap<V>, A::Error> {
                let mut entries: Vec<(S<String>, V)> = Vec::new();
                while let Some((key, value)) = map.next_entry::<S<String>, V>()? {
                    entries.push((key, value));
                }
                entries.sort_by_key(|(k, _)| k.span().start);
                Ok(FileOrderMap(entries))
            }
        }

        deserializer.deserialize_map(MapVisitor(PhantomData))
    }
}
