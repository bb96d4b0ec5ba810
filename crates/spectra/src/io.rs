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
//!   "missing header"). The names themselves are free (`wavelength_nm,k`).
//! - Every other line holds two numbers: a wavelength in nm and a value.
//!   Wavelengths are finite, positive and strictly increasing; values are
//!   finite (and non-negative or positive if the caller's [`ValueRules`] say
//!   so). At least two data lines.
//!
//! Every error names the file and the 1-based line number.

use std::path::Path;

use crate::{SpectraError, Tabulated, ValueRules};

/// Read a spectrum CSV file (see the module's `# Format`).
pub fn read_spectrum_csv(path: &Path, rules: &ValueRules) -> Result<Tabulated, SpectraError> {
    let text = std::fs::read_to_string(path).map_err(|error| SpectraError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    parse_spectrum_csv(&text, path, rules)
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
    let mut lambda = Vec::new();
    let mut values = Vec::new();
    let mut header_seen = false;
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
                        "missing header: the first line is data (`{line}`); add a header line `wavelength_nm,value` before it"
                    ),
                ));
            }
            if fields.len() != 2 {
                return Err(csv_err(
                    file,
                    line_no,
                    format!(
                        "the header `{line}` has {} columns; a spectrum CSV has exactly two: `wavelength_nm,value`",
                        fields.len()
                    ),
                ));
            }
            header_seen = true;
            continue;
        }
        if fields.len() != 2 {
            return Err(csv_err(
                file,
                line_no,
                format!("expected two comma-separated numbers `wavelength_nm,value`, found {} fields in `{line}`", fields.len()),
            ));
        }
        let num = |s: &str, what: &str| -> Result<f64, SpectraError> {
            let v: f64 = s
                .parse()
                .map_err(|_| csv_err(file, line_no, format!("{what} `{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(csv_err(
                    file,
                    line_no,
                    format!("{what} is {s}; only finite numbers are allowed"),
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
    Tabulated::new(lambda, values).map_err(|e| csv_err(file, last_line, e.to_string()))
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
