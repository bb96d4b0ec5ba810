//! Reading spectrum CSV files — the only I/O of the spectra crate.
//!
//! # Format
//! ```text
//! # optional comment lines start with '#'; blank lines are skipped
//! wavelength_nm,value
//! 380,0.012
//! 385,0.015
//! …
//! ```
//! - The first non-comment line is a header of exactly two column names; the
//!   first must not be a number (a file starting with data is refused as
//!   "missing header"). The names themselves are free (`wavelength_nm,k`),
//!   except that a value column named [`RELATIVE_COLUMN`] (`relative`) marks
//!   the values as relative (any scale): a scene must then give a `scale`
//!   wherever the quantity's absolute value matters (see [`crate::SpectrumSpec`]).
//! - Every other line holds two numbers: a wavelength in nm and a value.
//!   Wavelengths are finite, positive and strictly increasing; values are
//!   finite (and non-negative or positive if the caller's [`ValueRules`] say
//!   so). At least two data lines.
//!
//! Every error names the file and the 1-based line number, and quotes at
//! most a short, escaped [`excerpt`] of what it read.
//!
//! # Reading input files
//! [`read_input_file`] / [`read_input_text`] are the one way every stage
//! reads an input file (scene TOML, spectrum, EEM and size-histogram CSVs,
//! `.spectra`, `.ply`): only a regular file (after symlinks) is opened — a
//! device (`/dev/zero`), a FIFO, a socket or a directory is refused before
//! it can block or stream forever — and at most a size limit is read
//! ([`MAX_TEXT_INPUT_BYTES`] for text, [`MAX_DATA_INPUT_BYTES`] for the
//! binary stage files). Text must be UTF-8 without NUL bytes.

use std::io::Read;
use std::path::Path;

use crate::{SpectraError, Tabulated, ValueRules};

/// Largest text input (scene, CSV) read, bytes: 64 MiB.
pub const MAX_TEXT_INPUT_BYTES: u64 = 64 << 20;
/// Largest binary stage file (`.spectra`, `.ply`) read, bytes: 4 GiB.
pub const MAX_DATA_INPUT_BYTES: u64 = 4 << 30;
/// Longest excerpt of a file's content an error message quotes, characters.
pub const MAX_EXCERPT_CHARS: usize = 40;

/// At most [`MAX_EXCERPT_CHARS`] characters of `s`, with control
/// characters (escape sequences, NUL, line breaks) and other
/// non-printing characters escaped, and `…` where it was cut: what an
/// error message may quote of a file's content.
pub fn excerpt(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i == MAX_EXCERPT_CHARS {
            out.push('…');
            break;
        }
        if c.is_control()
            || matches!(c, '\u{200b}'..='\u{200f}' | '\u{2028}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{feff}')
        {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// [`excerpt`] for a message of several lines: each line escaped and cut at
/// 400 characters (room for a table's list of expected keys), the line
/// breaks kept.
pub fn excerpt_lines(s: &str) -> String {
    s.split('\n')
        .map(|line| {
            let mut out = String::new();
            for (i, c) in line.chars().enumerate() {
                if i == 400 {
                    out.push('…');
                    break;
                }
                if c.is_control() && c != '\t' {
                    out.extend(c.escape_default());
                } else {
                    out.push(c);
                }
            }
            out
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn input_err(path: &Path, message: String) -> SpectraError {
    SpectraError::Input {
        file: path.to_path_buf(),
        message,
    }
}

/// Reads a whole input file of at most `max_bytes` bytes: refused unless it
/// is a regular file (see the module's `# Reading input files`).
pub fn read_input_file(path: &Path, max_bytes: u64) -> Result<Vec<u8>, SpectraError> {
    let io = |error| SpectraError::Io {
        file: path.to_path_buf(),
        error,
    };
    let not_regular = |ft: std::fs::FileType| -> SpectraError {
        let kind = if ft.is_dir() {
            "a directory"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        input_err(path, format!("is {kind}; give the path of a file"))
    };
    // Checked before opening: opening a FIFO blocks until a writer comes.
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(not_regular(meta.file_type()));
    }
    let too_big = |n: u64| {
        input_err(
            path,
            format!("is {n} bytes or more, above the limit of {max_bytes} bytes for this kind of input; is it the right file?"),
        )
    };
    if meta.len() > max_bytes {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // Files that report no size (/proc) are read up to the limit, no further.
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_input_file`] for text: also refused unless UTF-8 without NUL
/// bytes (nothing of the content is quoted).
pub fn read_input_text(path: &Path, max_bytes: u64) -> Result<String, SpectraError> {
    let bytes = read_input_file(path, max_bytes)?;
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        return Err(input_err(
            path,
            format!("holds a NUL byte at offset {at}: a binary file, not UTF-8 text; is it the right file?"),
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        input_err(
            path,
            format!(
                "is not UTF-8 text (invalid byte at offset {}); save it as UTF-8",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// The value column name that marks a spectrum CSV as relative (any scale).
pub const RELATIVE_COLUMN: &str = "relative";

/// Read a spectrum CSV file (see the module's `# Format`).
pub fn read_spectrum_csv(path: &Path, rules: &ValueRules) -> Result<Tabulated, SpectraError> {
    read_spectrum_csv_labelled(path, rules).map(|(t, _)| t)
}

/// As [`read_spectrum_csv`], also returning the header's value column name
/// (e.g. `value`, `k`, or [`RELATIVE_COLUMN`]).
pub fn read_spectrum_csv_labelled(
    path: &Path,
    rules: &ValueRules,
) -> Result<(Tabulated, String), SpectraError> {
    let text = read_input_text(path, MAX_TEXT_INPUT_BYTES)?;
    parse_spectrum_csv_labelled(&text, path, rules)
}

fn csv_err(file: &Path, line: usize, message: String) -> SpectraError {
    SpectraError::Csv {
        file: file.to_path_buf(),
        line,
        message,
    }
}

/// Parse spectrum CSV text; `file` is only used in error messages.
pub fn parse_spectrum_csv(
    text: &str,
    file: &Path,
    rules: &ValueRules,
) -> Result<Tabulated, SpectraError> {
    parse_spectrum_csv_labelled(text, file, rules).map(|(t, _)| t)
}

/// As [`parse_spectrum_csv`], also returning the header's value column name.
pub fn parse_spectrum_csv_labelled(
    text: &str,
    file: &Path,
    rules: &ValueRules,
) -> Result<(Tabulated, String), SpectraError> {
    let mut lambda = Vec::new();
    let mut values = Vec::new();
    let mut header_seen = false;
    let mut value_column = String::new();
    let mut last_line = 0;
    for (idx, raw) in text.lines().enumerate() {
        let line_no = idx + 1;
        last_line = line_no;
        let line = raw.trim().trim_start_matches('\u{feff}');
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(|f| f.trim()).collect();
        if !header_seen {
            if fields[0].parse::<f64>().is_ok() {
                return Err(csv_err(
                    file,
                    line_no,
                    format!(
                        "missing header: the first line is data (`{}`); add a header line `wavelength_nm,value` before it",
                        excerpt(line)
                    ),
                ));
            }
            if fields.len() != 2 {
                return Err(csv_err(
                    file,
                    line_no,
                    format!(
                        "the header has {} columns; a spectrum CSV has exactly two: `wavelength_nm,value`",
                        fields.len()
                    ),
                ));
            }
            header_seen = true;
            value_column = fields[1].to_string();
            continue;
        }
        if fields.len() != 2 {
            return Err(csv_err(
                file,
                line_no,
                format!("expected two comma-separated numbers `wavelength_nm,value`, found {} fields in `{}`", fields.len(), excerpt(line)),
            ));
        }
        let num = |s: &str, what: &str| -> Result<f64, SpectraError> {
            let v: f64 = s.parse().map_err(|_| {
                csv_err(
                    file,
                    line_no,
                    format!("{what} `{}` is not a number", excerpt(s)),
                )
            })?;
            if !v.is_finite() {
                return Err(csv_err(
                    file,
                    line_no,
                    format!("{what} is {}; only finite numbers are allowed", excerpt(s)),
                ));
            }
            Ok(v)
        };
        let l = num(fields[0], "wavelength")?;
        let v = num(fields[1], "value")?;
        if l <= 0.0 {
            return Err(csv_err(
                file,
                line_no,
                format!("wavelength {l} nm is not positive"),
            ));
        }
        if let Some(&prev) = lambda.last() {
            if l <= prev {
                return Err(csv_err(
                    file,
                    line_no,
                    format!("wavelengths must strictly increase: {l} nm follows {prev} nm; sort the file and remove duplicates"),
                ));
            }
        }
        if let Some(msg) = rules.check_value(v) {
            return Err(csv_err(
                file,
                line_no,
                format!("value {v} at {l} nm: {msg}"),
            ));
        }
        lambda.push(l);
        values.push(v);
    }
    if !header_seen {
        return Err(csv_err(file, last_line.max(1), "the file is empty: expected a header `wavelength_nm,value` and at least two data lines".into()));
    }
    if lambda.len() < 2 {
        return Err(csv_err(
            file,
            last_line,
            format!(
                "only {} data line(s): a spectrum needs at least two samples",
                lambda.len()
            ),
        ));
    }
    Tabulated::new(lambda, values)
        .map(|t| (t, value_column))
        .map_err(|e| csv_err(file, last_line, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, rules: ValueRules) -> Result<Tabulated, SpectraError> {
        parse_spectrum_csv(text, Path::new("led.csv"), &rules)
    }

    fn err(text: &str, rules: ValueRules) -> String {
        parse(text, rules).unwrap_err().to_string()
    }

    #[test]
    fn good_file_with_comments_parses() {
        let t = parse(
            "# a comment\n\nwavelength_nm,value\n400,1\n500, 2.5\n",
            ValueRules::non_negative(),
        )
        .unwrap();
        assert_eq!(t.lambda_nm(), &[400.0, 500.0]);
        assert_eq!(t.values(), &[1.0, 2.5]);
    }

    #[test]
    fn every_bad_input_names_file_and_line() {
        let nn = ValueRules::non_negative();
        let cases: [(&str, ValueRules, usize, &str); 9] = [
            ("400,1\n500,2\n", nn, 1, "missing header"),
            (
                "wavelength_nm,value\n400,1\n450,abc\n",
                nn,
                3,
                "not a number",
            ),
            ("wavelength_nm,value\n400,1\n450,NaN\n", nn, 3, "finite"),
            ("wavelength_nm,value\n400,1\n450,inf\n", nn, 3, "finite"),
            ("wavelength_nm,value\n400,1\n450,-0.5\n", nn, 3, "negative"),
            (
                "wavelength_nm,value\n400,1\n400,2\n",
                nn,
                3,
                "strictly increase",
            ),
            (
                "wavelength_nm,value\n400,1\n390,2\n",
                nn,
                3,
                "strictly increase",
            ),
            ("wavelength_nm,value\n400,1\n", nn, 2, "at least two"),
            (
                "wavelength_nm,value\n400,1,3\n500,1\n",
                nn,
                2,
                "two comma-separated",
            ),
        ];
        for (text, rules, line, what) in cases {
            let e = err(text, rules);
            assert!(e.contains(&format!("led.csv:{line}:")), "{e}");
            assert!(e.contains(what), "{e} (expected `{what}`)");
        }
        // negative values are fine where the caller allows them
        assert!(parse("wavelength_nm,value\n400,1\n450,-0.5\n", ValueRules::any()).is_ok());
    }

    #[test]
    fn missing_file_names_the_file() {
        let e =
            read_spectrum_csv(Path::new("/nonexistent/dir/x.csv"), &ValueRules::any()).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/dir/x.csv"), "{e}");
    }
}
