//! Import of DBoW2 vocabularies (`TemplatedVocabulary::save` through `cv::FileStorage`, the
//! authors' `vocabulary.bow`, docs/method.md §1.4) from their OpenCV YAML text.
//!
//! The layout DBoW2 writes is
//! ```text
//! %YAML:1.0
//! ---
//! vocabulary:
//!    k: 9
//!    L: 5
//!    scoringType: 0
//!    weightingType: 0
//!    nodes:
//!       - { nodeId:1, parentId:0, weight:0.,
//!           descriptor:"252 188 ... 17 " }
//!    words:
//!       - { wordId:0, nodeId:10 }
//! ```
//! with the root (node 0) not listed, every node's descriptor as 32 space-separated byte values
//! and the IDF weight on the word nodes. The parser reads this block-mapping-of-flow-mappings
//! subset of YAML (any indentation, flow mappings over several lines, keys in any order) and
//! nothing more; gzip-compressed files must be decompressed first.

use crate::descriptor::{Descriptor, DESCRIPTOR_BYTES};
use crate::error::{corrupt, PlaceError};
use crate::vocabulary::{check_schemes, TreeNode, TreeWord, Vocabulary};

/// The contents of a DBoW2 vocabulary file, before validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Dbow2Vocabulary {
    /// Branching factor `k`.
    pub k: i64,
    /// Depth `L`.
    pub levels: i64,
    /// DBoW2 `ScoringType` code (0 = L1_NORM).
    pub scoring_type: i64,
    /// DBoW2 `WeightingType` code (0 = TF_IDF).
    pub weighting_type: i64,
    /// The non-root nodes, in file order.
    pub nodes: Vec<TreeNode>,
    /// The words, in file order.
    pub words: Vec<TreeWord>,
}

/// One `key:value` of a flow mapping, the value unquoted.
struct Entry<'a> {
    key: &'a str,
    value: &'a str,
}

/// The flow mappings `{ ... }` of a YAML sequence section, each split into its entries.
fn flow_mappings<'a>(section: &'a str, name: &str) -> Result<Vec<Vec<Entry<'a>>>, PlaceError> {
    let mut items = Vec::new();
    let mut rest = section;
    loop {
        rest = rest.trim_start_matches(|c: char| c.is_whitespace() || c == '-');
        if rest.is_empty() {
            return Ok(items);
        }
        let Some(body) = rest.strip_prefix('{') else {
            return Err(corrupt!(
                "DBoW2 `{name}` item {} is not a flow mapping `- {{ ... }}` (found {:?})",
                items.len(),
                rest.chars().take(20).collect::<String>()
            ));
        };
        let mut in_quotes = false;
        let mut end = None;
        let mut start = 0;
        let mut entries = Vec::new();
        for (i, c) in body.char_indices() {
            match c {
                '"' => in_quotes = !in_quotes,
                ',' | '}' if !in_quotes => {
                    let text = body[start..i].trim();
                    if !text.is_empty() {
                        entries.push(entry(text, name, items.len())?);
                    }
                    start = i + 1;
                    if c == '}' {
                        end = Some(i);
                        break;
                    }
                }
                _ => {}
            }
        }
        let Some(end) = end else {
            return Err(corrupt!(
                "DBoW2 `{name}` item {} is not closed by `}}` (truncated file?)",
                items.len()
            ));
        };
        items.push(entries);
        rest = &body[end + 1..];
    }
}

/// Splits `key:value` and removes double quotes around the value.
fn entry<'a>(text: &'a str, name: &str, item: usize) -> Result<Entry<'a>, PlaceError> {
    let Some((key, value)) = text.split_once(':') else {
        return Err(corrupt!(
            "DBoW2 `{name}` item {item}: expected `key:value`, found {text:?}"
        ));
    };
    let value = value.trim();
    let value = value
        .strip_prefix('"')
        .and_then(|v| v.strip_suffix('"'))
        .unwrap_or(value);
    Ok(Entry {
        key: key.trim(),
        value,
    })
}

/// The value of `key` in a flow mapping.
fn field<'a>(
    entries: &[Entry<'a>],
    key: &str,
    name: &str,
    item: usize,
) -> Result<&'a str, PlaceError> {
    entries
        .iter()
        .find(|e| e.key == key)
        .map(|e| e.value)
        .ok_or_else(|| corrupt!("DBoW2 `{name}` item {item} has no `{key}`"))
}

fn integer<T: TryFrom<i64>>(value: &str, what: &str) -> Result<T, PlaceError> {
    value
        .parse::<i64>()
        .ok()
        .and_then(|v| T::try_from(v).ok())
        .ok_or_else(|| corrupt!("{what} must be a non-negative integer, got {value:?}"))
}

/// DBoW2's `FORB::toString` form: 32 byte values separated by spaces.
fn descriptor(value: &str, item: usize) -> Result<Descriptor, PlaceError> {
    let mut bytes = [0u8; DESCRIPTOR_BYTES];
    let mut count = 0;
    for token in value.split_whitespace() {
        let byte = token.parse::<u8>().map_err(|_| {
            corrupt!("DBoW2 node {item}: descriptor value {token:?} is not a byte (0..=255)")
        })?;
        if count < DESCRIPTOR_BYTES {
            bytes[count] = byte;
        }
        count += 1;
    }
    if count != DESCRIPTOR_BYTES {
        return Err(corrupt!(
            "DBoW2 node {item}: a descriptor has {DESCRIPTOR_BYTES} byte values, got {count}"
        ));
    }
    Ok(Descriptor::from_bytes(&bytes))
}

/// Number of leading spaces.
fn indent(line: &str) -> usize {
    line.len() - line.trim_start_matches(' ').len()
}

impl Dbow2Vocabulary {
    /// Parses the OpenCV YAML text of a DBoW2 vocabulary (the `vocabulary` node).
    pub fn parse_yaml(text: &str) -> Result<Self, PlaceError> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let content = |l: &str| {
            let t = l.trim();
            !(t.is_empty() || t.starts_with('#') || t.starts_with('%') || t == "---")
        };
        if !lines.any(|(_, l)| indent(l) == 0 && l.trim_end() == "vocabulary:") {
            return Err(corrupt!(
                "not a DBoW2 vocabulary: no top-level `vocabulary:` node"
            ));
        }
        let mut scalars: Vec<(&str, &str, usize)> = Vec::new();
        let mut sections: Vec<(&str, String)> = Vec::new();
        let mut child_indent = None;
        for (number, line) in lines.filter(|(_, l)| content(l)) {
            let depth = indent(line);
            if depth == 0 {
                break;
            }
            let level = *child_indent.get_or_insert(depth);
            if depth > level {
                let Some((_, text)) = sections.last_mut() else {
                    return Err(corrupt!("line {number}: unexpected nested content"));
                };
                text.push_str(line);
                text.push('\n');
                continue;
            }
            let Some((key, value)) = line.trim().split_once(':') else {
                return Err(corrupt!("line {number}: expected `key: value`"));
            };
            let value = value.trim();
            if value.is_empty() || value == "[]" {
                sections.push((key, String::new()));
            } else {
                scalars.push((key, value, number));
            }
        }
        let scalar = |key: &str| -> Result<i64, PlaceError> {
            let (_, value, number) = scalars
                .iter()
                .find(|(k, _, _)| *k == key)
                .ok_or_else(|| corrupt!("DBoW2 vocabulary has no `{key}`"))?;
            value
                .parse::<i64>()
                .map_err(|_| corrupt!("line {number}: `{key}` must be an integer, got {value:?}"))
        };
        let section = |key: &str| {
            sections
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, text)| text.as_str())
                .ok_or_else(|| corrupt!("DBoW2 vocabulary has no `{key}` sequence"))
        };
        let nodes = flow_mappings(section("nodes")?, "nodes")?
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let weight = field(e, "weight", "nodes", i)?;
                Ok(TreeNode {
                    id: integer(field(e, "nodeId", "nodes", i)?, "nodeId")?,
                    parent: integer(field(e, "parentId", "nodes", i)?, "parentId")?,
                    weight: weight.parse().map_err(|_| {
                        corrupt!("DBoW2 node {i}: weight {weight:?} is not a number")
                    })?,
                    descriptor: descriptor(field(e, "descriptor", "nodes", i)?, i)?,
                })
            })
            .collect::<Result<Vec<_>, PlaceError>>()?;
        let words = flow_mappings(section("words")?, "words")?
            .iter()
            .enumerate()
            .map(|(i, e)| {
                Ok(TreeWord {
                    word: integer(field(e, "wordId", "words", i)?, "wordId")?,
                    node: integer(field(e, "nodeId", "words", i)?, "nodeId")?,
                })
            })
            .collect::<Result<Vec<_>, PlaceError>>()?;
        Ok(Self {
            k: scalar("k")?,
            levels: scalar("L")?,
            scoring_type: scalar("scoringType")?,
            weighting_type: scalar("weightingType")?,
            nodes,
            words,
        })
    }
}

impl Vocabulary {
    /// Builds a vocabulary from a DBoW2 vocabulary, validating the tree as
    /// [`Vocabulary::from_tree`] does; scoring types other than L1 and weightings other than
    /// TF-IDF are refused with [`PlaceError::Unsupported`].
    pub fn from_dbow2(dbow2: &Dbow2Vocabulary) -> Result<Self, PlaceError> {
        check_schemes(dbow2.scoring_type, dbow2.weighting_type)?;
        let k = usize::try_from(dbow2.k).map_err(|_| corrupt!("k = {} is negative", dbow2.k))?;
        let levels = usize::try_from(dbow2.levels)
            .map_err(|_| corrupt!("L = {} is negative", dbow2.levels))?;
        Self::from_tree(k, levels, &dbow2.nodes, &dbow2.words)
    }

    /// Parses and builds a DBoW2 vocabulary from its OpenCV YAML text.
    pub fn from_dbow2_yaml(text: &str) -> Result<Self, PlaceError> {
        Self::from_dbow2(&Dbow2Vocabulary::parse_yaml(text)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vocabulary::tests::small_tree;
    use proptest::arbitrary::Arbitrary;
    use std::fmt::Write;

    fn bytes_string(d: &Descriptor) -> String {
        d.to_bytes().iter().fold(String::new(), |mut text, b| {
            let _ = write!(text, "{b} ");
            text
        })
    }

    /// `nodes` and `words` as DBoW2 + OpenCV write them.
    fn yaml(scoring: i64, nodes: &[TreeNode], words: &[TreeWord]) -> String {
        let mut text = format!(
            "%YAML:1.0\n---\nvocabulary:\n   k: 2\n   L: 2\n   scoringType: {scoring}\n   \
             weightingType: 0\n   nodes:\n"
        );
        for n in nodes {
            let _ = writeln!(
                text,
                "      - {{ nodeId:{}, parentId:{}, weight:{:?},\n          descriptor:\"{}\" }}",
                n.id,
                n.parent,
                n.weight,
                bytes_string(&n.descriptor)
            );
        }
        text += "   words:\n";
        for w in words {
            let _ = writeln!(text, "      - {{ wordId:{}, nodeId:{} }}", w.word, w.node);
        }
        text
    }

    #[test]
    fn reads_the_dbow2_layout() -> Result<(), PlaceError> {
        let (nodes, words) = small_tree();
        let text = yaml(0, &nodes, &words);
        let parsed = Dbow2Vocabulary::parse_yaml(&text)?;
        assert_eq!((parsed.k, parsed.levels), (2, 2));
        assert_eq!(parsed.nodes, nodes);
        assert_eq!(parsed.words, words);
        assert_eq!(
            Vocabulary::from_dbow2(&parsed)?,
            Vocabulary::from_tree(2, 2, &nodes, &words)?
        );
        Ok(())
    }

    #[test]
    fn accepts_key_order_spacing_and_line_breaks() -> Result<(), PlaceError> {
        let d = bytes_string(&Descriptor::default());
        let text = format!(
            "%YAML 1.2\n---\nother: 1\nvocabulary:\n  weightingType: 0\n  scoringType: 0\n  \
             L: 1\n  k: 2\n  words:\n    - {{ nodeId: 1, wordId: 0 }}\n    - {{ wordId:1,\n      \
             nodeId:2 }}\n  nodes:\n    - {{ descriptor:\"{d}\", weight: 0.5, parentId: 0,\n      \
             nodeId: 1 }}\n    - {{ nodeId:2, parentId:0, weight:1.,\n      descriptor:\"{d}\" }}\n"
        );
        let v = Vocabulary::from_dbow2_yaml(&text)?;
        assert_eq!((v.k(), v.levels(), v.words()), (2, 1, 2));
        assert_eq!(v.idf(), &[0.5, 1.0]);
        Ok(())
    }

    proptest::proptest! {
        /// Arbitrary text, or a valid file with a few characters replaced, is an error or a
        /// valid vocabulary, never a panic.
        #[test]
        fn arbitrary_or_edited_text_never_panics(
            text in "\\PC{0,200}",
            edits in proptest::collection::vec((proptest::sample::Index::arbitrary(), proptest::char::any()), 1..4),
        ) {
            let _ = Vocabulary::from_dbow2_yaml(&text);
            let (nodes, words) = small_tree();
            let mut chars: Vec<char> = yaml(0, &nodes, &words).chars().collect();
            for (at, c) in &edits {
                let i = at.index(chars.len());
                chars[i] = *c;
            }
            let edited: String = chars.into_iter().collect();
            if let Ok(v) = Vocabulary::from_dbow2_yaml(&edited) {
                let _ = v.transform(&[Descriptor::default()]);
            }
        }
    }

    #[test]
    fn refuses_other_scoring_and_malformed_files() {
        let (nodes, words) = small_tree();
        let good = yaml(0, &nodes, &words);
        assert!(matches!(
            Vocabulary::from_dbow2_yaml(&yaml(2, &nodes, &words)),
            Err(PlaceError::Unsupported(m)) if m.contains("CHI_SQUARE")
        ));
        // A file cut anywhere before its last `}` is an error, never a panic.
        let last = good.rfind('}').unwrap_or(0);
        for n in 0..=last {
            assert!(
                Vocabulary::from_dbow2_yaml(&good[..n]).is_err(),
                "cut at {n}"
            );
        }
        for bad in [
            "",
            "vocabulary:\n",
            "vocabulary:\n   k: x\n",
            &good.replace("descriptor:\"0 ", "descriptor:\"0 1 "),
            &good.replace("descriptor:\"255 ", "descriptor:\"256 "),
            &good.replace("parentId:2", "parentId:-2"),
            &good.replace("wordId:2", "wordId:0"),
            &good.replace("- {", "- ["),
            &good.replace(" }\n   words", "\n   words"),
        ] {
            assert!(Vocabulary::from_dbow2_yaml(bad).is_err(), "{bad}");
        }
    }
}
