//! Mesh handles for `mesh deform`: a CSV with the header `vertex,x,y,z`, one handle a line
//! (a vertex index of the mesh and where it goes, mm).

use stretchcap_deform::arap::Handle;

/// Why a handles file cannot be used; each names the file and the line.
#[derive(Debug, thiserror::Error)]
pub enum HandlesCsvError {
    /// The CSV itself is broken.
    #[error("{file}: {source}")]
    Csv {
        /// The file.
        file: String,
        /// What the CSV reader said.
        #[source]
        source: csv::Error,
    },
    /// A header, index or number that cannot be used.
    #[error("{file}: line {line}: {message}")]
    Value {
        /// The file.
        file: String,
        /// The line (1: the header).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// No handle at all.
    #[error("{file}: no handles")]
    Empty {
        /// The file.
        file: String,
    },
}

/// Reads the handles in `bytes` (`file` names them in errors) for a mesh of `vertices`.
pub fn parse_handles_csv(bytes: &[u8], file: &str, vertices: usize) -> Result<Vec<Handle>, HandlesCsvError> {
    let csv_err = |source| HandlesCsvError::Csv { file: file.to_string(), source };
    let value = |line: u64, message: String| HandlesCsvError::Value { file: file.to_string(), line, message };
    let mut reader = csv::Reader::from_reader(bytes);
    let headers = reader.headers().map_err(csv_err)?.clone();
    let want = ["vertex", "x", "y", "z"];
    if headers.len() < 4 || (0..4).any(|i| headers.get(i).map(str::trim) != Some(want[i])) {
        let got: Vec<&str> = headers.iter().collect();
        return Err(value(1, format!("the header must be `vertex,x,y,z`, got {got:?}")));
    }
    let mut handles = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize| record.get(i).map(str::trim).unwrap_or("");
        let vertex: u32 =
            field(0).parse().map_err(|_| value(line, format!("vertex {:?} is not an index", field(0))))?;
        if vertex as usize >= vertices {
            return Err(value(line, format!("vertex {vertex} does not exist; the mesh has {vertices}")));
        }
        let mut position = [0.0; 3];
        for (k, p) in position.iter_mut().enumerate() {
            *p = field(k + 1)
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| value(line, format!("{} {:?} is not a number", want[k + 1], field(k + 1))))?;
        }
        handles.push(Handle { vertex, position });
    }
    if handles.is_empty() {
        return Err(HandlesCsvError::Empty { file: file.to_string() });
    }
    Ok(handles)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn handles_are_read_and_bad_lines_named() {
        let h = parse_handles_csv(b"vertex,x,y,z\n3, 1.5,2,-3\n0,0,0,0\n", "h.csv", 4).unwrap();
        assert_eq!(h.len(), 2);
        assert_eq!((h[0].vertex, h[0].position), (3, [1.5, 2.0, -3.0]));
        let e = parse_handles_csv(b"vertex,x,y,z\n4,0,0,0\n", "h.csv", 4).unwrap_err().to_string();
        assert!(e.contains("h.csv: line 2: vertex 4 does not exist"), "{e}");
        let e = parse_handles_csv(b"vertex,x,y,z\n1,0,nan,0\n", "h.csv", 4).unwrap_err().to_string();
        assert!(e.contains("line 2: y \"nan\" is not a number"), "{e}");
        let e = parse_handles_csv(b"v,x,y,z\n", "h.csv", 4).unwrap_err().to_string();
        assert!(e.contains("line 1: the header"), "{e}");
        assert!(matches!(parse_handles_csv(b"vertex,x,y,z\n", "h.csv", 4), Err(HandlesCsvError::Empty { .. })));
    }
}
