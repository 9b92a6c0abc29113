//! Our own speed, for the following-distance check: a constant from a flag, or a
//! per-frame series from a CSV of `ts_ms,speed_mps` (or `speed_kmh`).

use std::path::Path;

use crate::error::{Error, Result};

/// Our own speed over time.
#[derive(Debug, Clone, Default)]
pub enum EgoSpeed {
    /// Not known.
    #[default]
    Unknown,
    /// The same speed throughout.
    Constant {
        /// Metres per second.
        mps: f64,
    },
    /// (time s, speed m/s), in time order.
    Series(Vec<(f64, f64)>),
}

impl EgoSpeed {
    /// Speed at `ts_s`: the latest sample at or before it (the first before the series starts).
    pub fn at(&self, ts_s: f64) -> Option<f64> {
        match self {
            EgoSpeed::Unknown => None,
            EgoSpeed::Constant { mps } => Some(*mps),
            EgoSpeed::Series(s) => {
                let after = s.partition_point(|(t, _)| *t <= ts_s);
                s.get(after.saturating_sub(1)).map(|(_, v)| *v)
            }
        }
    }

    /// Reads a CSV with a `ts_ms` column and a `speed_mps` or `speed_kmh` column.
    pub fn from_csv(path: &Path) -> Result<EgoSpeed> {
        let file = std::fs::File::open(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => Error::NotFound {
                path: path.to_path_buf(),
            },
            _ => Error::io(path, e),
        })?;
        Self::from_reader(path, file)
    }

    /// Parses a speed CSV from `file`; `path` names it in errors.
    pub fn from_reader(path: &Path, file: impl std::io::Read) -> Result<EgoSpeed> {
        let bad = |line: usize, column: &str, reason: String| Error::Dataset {
            path: path.to_path_buf(),
            line,
            column: column.into(),
            reason,
        };
        let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(file);
        let headers = reader.headers().map_err(|e| bad(1, "header", e.to_string()))?.clone();
        let col = |n: &str| headers.iter().position(|h| h == n);
        let ts = col("ts_ms").ok_or_else(|| bad(1, "ts_ms", "missing column 'ts_ms'".into()))?;
        let (speed, unit, name) = match (col("speed_mps"), col("speed_kmh")) {
            (Some(c), _) => (c, 1.0, "speed_mps"),
            (None, Some(c)) => (c, crate::units::kmh_to_mps(1.0), "speed_kmh"),
            _ => {
                return Err(bad(
                    1,
                    "speed_mps",
                    "missing column 'speed_mps' (or 'speed_kmh')".into(),
                ))
            }
        };
        let mut series = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let line = i + 2;
            let record = record.map_err(|e| bad(line, "any", e.to_string()))?;
            let num = |c: usize, n: &str| -> Result<f64> {
                let cell = record.get(c).unwrap_or("");
                cell.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(line, n, format!("'{cell}' is not a number")))
            };
            series.push((num(ts, "ts_ms")? / 1000.0, num(speed, name)? * unit));
        }
        series.sort_by(|a, b| a.0.total_cmp(&b.0));
        if series.is_empty() {
            return Err(bad(2, "ts_ms", "no rows".into()));
        }
        Ok(EgoSpeed::Series(series))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn fuzz_speed_csvs_never_panic_and_errors_name_the_file(text in crate::fuzz::text_like(&[
            "ts_ms,speed_mps\n0,10\n40,10.5\n80,11\n",
            "ts_ms,speed_kmh\n0,50\n1000,52\n",
        ])) {
            if let Err(e) = EgoSpeed::from_reader(Path::new("fuzz-speed.csv"), text.as_bytes()) {
                proptest::prop_assert!(e.to_string().contains("fuzz-speed.csv"), "{}", e);
            }
        }
    }

    #[test]
    fn series_takes_the_latest_sample_and_csv_errors_name_the_cell() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("speed.csv");
        std::fs::write(&p, "ts_ms,speed_kmh\n0,36\n1000,72\n").unwrap();
        let s = EgoSpeed::from_csv(&p).unwrap();
        assert_eq!(s.at(-1.0), Some(10.0));
        assert_eq!(s.at(0.5), Some(10.0));
        assert!((s.at(1.5).unwrap() - 20.0).abs() < 1e-9);
        std::fs::write(&p, "ts_ms,speed_mps\n0,fast\n").unwrap();
        let err = EgoSpeed::from_csv(&p).unwrap_err().to_string();
        assert!(
            err.contains("line 2") && err.contains("speed_mps") && err.contains("fast"),
            "{err}"
        );
    }
}
