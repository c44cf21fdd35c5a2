//! One value per stress formula, with the formula keys of DESIGN.md.

use serde::{Deserialize, Serialize};

/// The formula keys in the order of DESIGN.md's table (and of `history.csv`).
pub const FORMULA_KEYS: [&str; 8] = [
    "weber",
    "drescher",
    "bagi",
    "de_saxce",
    "nicot",
    "nicot_modified",
    "de_saxce_modified",
    "static_equivalence",
];

/// One `T` for each of the eight formulas; serialises as a JSON object whose
/// keys are exactly [`FORMULA_KEYS`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PerFormula<T> {
    pub weber: T,
    pub drescher: T,
    pub bagi: T,
    pub de_saxce: T,
    pub nicot: T,
    pub nicot_modified: T,
    pub de_saxce_modified: T,
    pub static_equivalence: T,
}

impl<T> PerFormula<T> {
    /// The values in [`FORMULA_KEYS`] order, paired with their keys.
    pub fn entries(&self) -> [(&'static str, &T); 8] {
        [
            (FORMULA_KEYS[0], &self.weber),
            (FORMULA_KEYS[1], &self.drescher),
            (FORMULA_KEYS[2], &self.bagi),
            (FORMULA_KEYS[3], &self.de_saxce),
            (FORMULA_KEYS[4], &self.nicot),
            (FORMULA_KEYS[5], &self.nicot_modified),
            (FORMULA_KEYS[6], &self.de_saxce_modified),
            (FORMULA_KEYS[7], &self.static_equivalence),
        ]
    }

    /// The value of one formula by its key, `None` for an unknown key.
    pub fn get(&self, key: &str) -> Option<&T> {
        self.entries()
            .into_iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v)
    }

    /// Apply `f` to every value, keeping the keys.
    pub fn map<U>(&self, mut f: impl FnMut(&T) -> U) -> PerFormula<U> {
        PerFormula {
            weber: f(&self.weber),
            drescher: f(&self.drescher),
            bagi: f(&self.bagi),
            de_saxce: f(&self.de_saxce),
            nicot: f(&self.nicot),
            nicot_modified: f(&self.nicot_modified),
            de_saxce_modified: f(&self.de_saxce_modified),
            static_equivalence: f(&self.static_equivalence),
        }
    }
}
