//! Reading a TOML spec key by key: typed values with the dotted key in every message,
//! unknown keys rejected, numbers printed in short form.
use std::fmt;

/// A spec error that names the offending key.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// Dotted key (`boundary.q0`, `method.pin[1].value`), or `spec` for a syntax error.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

impl std::error::Error for SpecError {}

/// The error `message` at `key`.
pub fn err(key: &str, message: impl fmt::Display) -> SpecError {
    SpecError {
        key: key.into(),
        message: message.to_string(),
    }
}

/// A number in short form, the shortest digits that read back the same: `0.25`, `-0.0`,
/// `1e12`, `5e-324` (an exponent below 1e-4 and from 1e6 on).
pub fn short(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v:?}")
    }
}

/// Numbers in short form, `[a, b, c]`.
pub fn short_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| short(*x)).collect();
    format!("[{}]", items.join(", "))
}

/// What a TOML value is, for messages: `integer 5`, `string "x"`, `an array of 5`.
fn describe(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("string {s:?}"),
        toml::Value::Integer(i) => format!("integer {i}"),
        toml::Value::Float(f) => format!("number {}", short(*f)),
        toml::Value::Boolean(b) => format!("boolean {b}"),
        toml::Value::Datetime(d) => format!("date-time {d}"),
        toml::Value::Array(a) => format!("an array of {} elements", a.len()),
        toml::Value::Table(_) => "a table".into(),
    }
}

/// Parse TOML text into its root table (a syntax error names its line).
pub fn parse_toml(text: &str) -> Result<toml::Table, SpecError> {
    text.parse::<toml::Table>().map_err(|e| {
        let key = match e.span() {
            Some(span) => {
                let line = text[..span.start.min(text.len())].lines().count().max(1);
                format!("spec (line {line})")
            }
            None => "spec".into(),
        };
        err(&key, e.message().trim())
    })
}

/// One table of the spec, its dotted path and the keys it may hold.
pub struct Section<'a> {
    path: String,
    table: &'a toml::Table,
}

impl<'a> Section<'a> {
    /// The table at `path` (`""` for the root); every key not in `known` is an error.
    pub fn new(path: &str, table: &'a toml::Table, known: &[&str]) -> Result<Self, SpecError> {
        let s = Self {
            path: path.into(),
            table,
        };
        for k in table.keys() {
            if !known.contains(&k.as_str()) {
                return Err(err(
                    &s.key(k),
                    format!("unknown key (expected one of: {})", known.join(", ")),
                ));
            }
        }
        Ok(s)
    }

    /// The dotted path of `k` in this table.
    pub fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.into()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    /// Whether the key is present.
    pub fn has(&self, k: &str) -> bool {
        self.table.contains_key(k)
    }

    /// The keys present among `keys`.
    pub fn present<'k>(&self, keys: &[&'k str]) -> Vec<&'k str> {
        keys.iter().copied().filter(|k| self.has(k)).collect()
    }

    /// A required key's value.
    fn required<T>(&self, k: &str, v: Result<Option<T>, SpecError>) -> Result<T, SpecError> {
        v?.ok_or_else(|| err(&self.key(k), "missing (required)"))
    }

    /// A finite number (integers are accepted).
    pub fn number(&self, k: &str) -> Result<Option<f64>, SpecError> {
        self.table
            .get(k)
            .map(|v| number_value(&self.key(k), v))
            .transpose()
    }

    /// A required finite number.
    pub fn number_req(&self, k: &str) -> Result<f64, SpecError> {
        self.required(k, self.number(k))
    }

    /// An array of exactly `N` finite numbers.
    pub fn vector<const N: usize>(&self, k: &str) -> Result<Option<[f64; N]>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        vector_value::<N>(&self.key(k), v).map(Some)
    }

    /// A required array of exactly `N` finite numbers.
    pub fn vector_req<const N: usize>(&self, k: &str) -> Result<[f64; N], SpecError> {
        self.required(k, self.vector::<N>(k))
    }

    /// Three numbers or a 3x3 matrix (three rows of three numbers).
    pub fn vector_or_matrix(&self, k: &str) -> Result<Option<VectorOrMatrix>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        let key = self.key(k);
        let forms = "three principal values [a, b, c] or a 3x3 matrix [[..], [..], [..]]";
        let toml::Value::Array(a) = v else {
            return Err(err(&key, format!("expected {forms}, got {}", describe(v))));
        };
        if a.iter().all(|x| matches!(x, toml::Value::Array(_))) && !a.is_empty() {
            if a.len() != 3 {
                return Err(err(
                    &key,
                    format!("expected {forms}, got a matrix of {} rows", a.len()),
                ));
            }
            let mut m = [[0.0; 3]; 3];
            for (i, row) in a.iter().enumerate() {
                m[i] = vector_value::<3>(&format!("{key}[{i}]"), row)?;
            }
            return Ok(Some(VectorOrMatrix::Matrix(m)));
        }
        if a.iter().any(|x| matches!(x, toml::Value::Array(_))) {
            return Err(err(
                &key,
                format!("expected {forms}, got a mix of rows and numbers"),
            ));
        }
        vector_value::<3>(&key, v)
            .map(VectorOrMatrix::Vector)
            .map(Some)
            .map_err(|e| err(&key, format!("expected {forms}: {}", e.message)))
    }

    /// An integer in `lo..=hi`.
    pub fn integer(&self, k: &str, lo: i64, hi: i64) -> Result<Option<i64>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        let key = self.key(k);
        let toml::Value::Integer(i) = v else {
            return Err(err(
                &key,
                format!("expected an integer, got {}", describe(v)),
            ));
        };
        if *i < lo || *i > hi {
            return Err(err(&key, format!("must be in {lo}..={hi}, got {i}")));
        }
        Ok(Some(*i))
    }

    /// A count (non-negative integer) in `lo..=hi`.
    pub fn count(&self, k: &str, lo: usize, hi: usize) -> Result<Option<usize>, SpecError> {
        Ok(self
            .integer(k, lo as i64, hi.min(i64::MAX as usize) as i64)?
            .map(|i| i as usize))
    }

    /// A string, one of `choices`.
    pub fn choice(&self, k: &str, choices: &[&'a str]) -> Result<Option<&'a str>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        let key = self.key(k);
        let list = choices
            .iter()
            .map(|c| format!("{c:?}"))
            .collect::<Vec<_>>()
            .join(", ");
        let toml::Value::String(s) = v else {
            return Err(err(
                &key,
                format!("expected a string, one of {list}; got {}", describe(v)),
            ));
        };
        choices
            .iter()
            .find(|c| **c == s.as_str())
            .copied()
            .map(Some)
            .ok_or_else(|| {
                err(
                    &key,
                    format!("unknown value {s:?} (expected one of {list})"),
                )
            })
    }

    /// A boolean.
    pub fn boolean(&self, k: &str) -> Result<Option<bool>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        match v {
            toml::Value::Boolean(b) => Ok(Some(*b)),
            other => Err(err(
                &self.key(k),
                format!("expected true or false, got {}", describe(other)),
            )),
        }
    }

    /// A sub-table (`[path.k]`), with its known keys.
    pub fn section(&self, k: &str, known: &[&str]) -> Result<Option<Section<'a>>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(None);
        };
        match v {
            toml::Value::Table(t) => Section::new(&self.key(k), t, known).map(Some),
            other => Err(err(
                &self.key(k),
                format!(
                    "expected a table [{}], got {}",
                    self.key(k),
                    describe(other)
                ),
            )),
        }
    }

    /// A required sub-table.
    pub fn section_req(&self, k: &str, known: &[&str]) -> Result<Section<'a>, SpecError> {
        self.section(k, known)?
            .ok_or_else(|| err(&self.key(k), format!("missing table [{}]", self.key(k))))
    }

    /// An array of tables (`[[path.k]]`), each with its known keys.
    pub fn sections(&self, k: &str, known: &[&str]) -> Result<Vec<Section<'a>>, SpecError> {
        let Some(v) = self.table.get(k) else {
            return Ok(vec![]);
        };
        let key = self.key(k);
        let toml::Value::Array(a) = v else {
            return Err(err(
                &key,
                format!("expected tables [[{key}]], got {}", describe(v)),
            ));
        };
        a.iter()
            .enumerate()
            .map(|(i, v)| match v {
                toml::Value::Table(t) => Section::new(&format!("{key}[{i}]"), t, known),
                other => Err(err(
                    &format!("{key}[{i}]"),
                    format!("expected a table, got {}", describe(other)),
                )),
            })
            .collect()
    }
}

/// Three numbers or a 3x3 matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VectorOrMatrix {
    /// `[a, b, c]`.
    Vector([f64; 3]),
    /// Rows of a 3x3 matrix.
    Matrix([[f64; 3]; 3]),
}

fn number_value(key: &str, v: &toml::Value) -> Result<f64, SpecError> {
    let x = match v {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        other => {
            return Err(err(
                key,
                format!("expected a number, got {}", describe(other)),
            ))
        }
    };
    if !x.is_finite() {
        return Err(err(
            key,
            format!("must be a finite number, got {}", short(x)),
        ));
    }
    Ok(x)
}

fn vector_value<const N: usize>(key: &str, v: &toml::Value) -> Result<[f64; N], SpecError> {
    let toml::Value::Array(a) = v else {
        return Err(err(
            key,
            format!("expected an array of {N} numbers, got {}", describe(v)),
        ));
    };
    if a.len() != N {
        return Err(err(key, format!("expected {N} numbers, got {}", a.len())));
    }
    let mut out = [0.0; N];
    for (i, x) in a.iter().enumerate() {
        out[i] = number_value(&format!("{key}[{i}]"), x)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        parse_toml(text).unwrap()
    }

    #[test]
    fn values_are_typed_and_errors_name_the_key() {
        let t = table("a = [1, 2.5, -0.0]\nb = [1, 2]\nc = \"x\"\nd = 5\ne = nan\nf = 1e308\ng = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nh = [[1, 0, 0], 1]\n");
        let s = Section::new("t", &t, &["a", "b", "c", "d", "e", "f", "g", "h"]).unwrap();
        assert_eq!(s.vector::<3>("a").unwrap(), Some([1.0, 2.5, -0.0]));
        let e = s.vector::<3>("b").unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.message.as_str()),
            ("t.b", "expected 3 numbers, got 2")
        );
        assert_eq!(
            s.vector::<1>("a").unwrap_err().message,
            "expected 1 numbers, got 3"
        );
        assert_eq!(s.choice("c", &["x", "y"]).unwrap(), Some("x"));
        let e = s.choice("d", &["x", "y"]).unwrap_err();
        assert!(
            e.message.contains("expected a string") && e.message.contains("integer 5"),
            "{e}"
        );
        assert_eq!(s.count("d", 1, 10).unwrap(), Some(5));
        assert_eq!(
            s.count("d", 6, 10).unwrap_err().message,
            "must be in 6..=10, got 5"
        );
        assert!(s
            .count("a", 0, 10)
            .unwrap_err()
            .message
            .contains("expected an integer"));
        assert_eq!(
            s.number("e").unwrap_err().message,
            "must be a finite number, got NaN"
        );
        assert_eq!(s.number("f").unwrap(), Some(1e308));
        assert!(matches!(
            s.vector_or_matrix("g").unwrap(),
            Some(VectorOrMatrix::Matrix(_))
        ));
        assert!(matches!(
            s.vector_or_matrix("a").unwrap(),
            Some(VectorOrMatrix::Vector(_))
        ));
        let e = s.vector_or_matrix("h").unwrap_err();
        assert!(e.message.contains("3x3 matrix"), "{e}");
        let e = s.vector_or_matrix("c").unwrap_err();
        assert!(
            e.message.contains("principal values") && e.message.contains("string"),
            "{e}"
        );
        assert_eq!(s.number("missing").unwrap(), None);
        assert_eq!(s.number_req("missing").unwrap_err().key, "t.missing");
    }

    #[test]
    fn unknown_keys_and_syntax_errors() {
        let t = table("good = 1\ncolour = 2\n");
        let e = Section::new("body", &t, &["good"]).err().unwrap();
        assert_eq!(e.key, "body.colour");
        assert!(e.message.contains("unknown key"));
        let e = parse_toml("a = 1\nb = \n").unwrap_err();
        assert_eq!(e.key, "spec (line 2)");
        assert_eq!(short(1e308), "1e308");
        assert_eq!(short(1e12), "1e12");
        assert_eq!(short(-2.5e-7), "-2.5e-7");
        assert_eq!(short(1234.5), "1234.5");
        assert_eq!(short_list(&[5e-324, 0.5]), "[5e-324, 0.5]");
    }
}
