//! The mesh file parsers behind [`crate::mesh::io`], one file per format, and the text
//! helpers they share: lines with their numbers, tokens, checked counts, coordinates and
//! vertex indices, reservation caps, and message shortening.

pub(crate) mod obj;
pub(crate) mod off;
pub(crate) mod ply;
pub(crate) mod stl;

use super::MeshError;

fn parse_err(name: &str, line: Option<usize>, message: impl Into<String>) -> MeshError {
    MeshError::Parse {
        path: name.to_string(),
        line,
        message: message.into(),
    }
}

/// Iterator over the lines of a byte buffer: `(1-based line number, line without the line
/// terminator)`. Accepts `\n` and `\r\n`.
struct Lines<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Lines<'a> {
    fn new(data: &'a [u8], first_line: usize) -> Self {
        Lines {
            rest: data,
            line: first_line.saturating_sub(1),
        }
    }

    /// Number of bytes not yet consumed.
    fn remaining(&self) -> usize {
        self.rest.len()
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);
    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        self.line += 1;
        let empty: &'a [u8] = &[];
        let (mut line, rest) = match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => {
                let (line, rest) = self.rest.split_at_checked(i).unwrap_or((self.rest, empty));
                (line, rest.get(1..).unwrap_or(empty))
            }
            None => (self.rest, empty),
        };
        self.rest = rest;
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        Some((self.line, line))
    }
}

/// Decodes one line as UTF-8 and removes a `#` comment.
fn text_line<'a>(name: &str, line_no: usize, raw: &'a [u8]) -> Result<&'a str, MeshError> {
    let s = std::str::from_utf8(raw).map_err(|e| {
        parse_err(
            name,
            Some(line_no),
            format!(
                "not valid UTF-8 text (byte {} of the line); is this a binary file?",
                e.valid_up_to() + 1
            ),
        )
    })?;
    Ok(match s.find('#') {
        Some(i) => &s[..i],
        None => s,
    })
}

/// A line with at least one token: its number, first token and the other tokens.
struct TokenLine<'a> {
    line: usize,
    first: &'a str,
    rest: Vec<&'a str>,
}

/// The next line that has at least one token (after comment removal).
fn next_content_line<'a>(
    name: &str,
    lines: &mut Lines<'a>,
) -> Result<Option<TokenLine<'a>>, MeshError> {
    for (no, raw) in lines.by_ref() {
        let text = text_line(name, no, raw)?;
        let mut tokens = text.split_ascii_whitespace();
        if let Some(first) = tokens.next() {
            return Ok(Some(TokenLine {
                line: no,
                first,
                rest: tokens.collect(),
            }));
        }
    }
    Ok(None)
}

fn parse_coord(name: &str, line: usize, token: &str) -> Result<f64, MeshError> {
    token
        .parse::<f64>()
        .map_err(|_| parse_err(name, Some(line), format!("invalid coordinate '{token}'")))
}

fn parse_count(name: &str, line: usize, token: &str, what: &str) -> Result<usize, MeshError> {
    token.parse::<usize>().map_err(|_| {
        parse_err(
            name,
            Some(line),
            format!("invalid {what} '{token}' (expected a non-negative integer)"),
        )
    })
}

/// Converts a signed index to a vertex index, checking the range.
fn checked_index(
    name: &str,
    line: Option<usize>,
    face: usize,
    index: i64,
    vertex_count: usize,
) -> Result<usize, MeshError> {
    match usize::try_from(index) {
        Ok(i) if i < vertex_count => Ok(i),
        _ => Err(MeshError::IndexOutOfRange {
            path: name.to_string(),
            line,
            face,
            index,
            vertex_count,
        }),
    }
}

/// Capacity to reserve for `count` announced elements of at least `min_bytes` bytes each
/// when only `remaining` bytes are left.
fn capped(count: usize, remaining: usize, min_bytes: usize) -> usize {
    count.min(remaining / min_bytes.max(1) + 1)
}

/// A token for a message: at most 40 characters, control characters escaped.
fn truncate_token(token: &str) -> String {
    const MAX: usize = 40;
    let mut out: String = token
        .chars()
        .take(MAX)
        .flat_map(|c| {
            let escaped: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            escaped
        })
        .collect();
    if token.chars().count() > MAX {
        out.push_str("...");
    }
    out
}

fn truncate_message(s: &str) -> String {
    const MAX: usize = 300;
    if s.chars().count() > MAX {
        let head: String = s.chars().take(MAX).collect();
        format!("{head}...")
    } else {
        s.to_string()
    }
}
