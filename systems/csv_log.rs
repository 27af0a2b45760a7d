//! The CSV log of a render, `<stem>.csv` ([`LOG_COLUMNS`]; docs/formats.md): created with its
//! header when the run starts, one row appended after every image is on disk, the final image's
//! row (`step` = `final`) last.
//!
//! The header is written to a temporary name and renamed, like every output; the rows are then
//! appended in place, each formatted whole by the `csv` crate (which quotes a field holding a
//! comma, a quote or a line break) and appended with one write, so a reader — or a run killed
//! half-way — sees the header and whole rows, one per image written so far. An intermediate's
//! row is appended by the writer thread right after it wrote the image, so the log never names
//! a file that is not there.

use std::{
    fs::File,
    io::Write,
    path::{Path, PathBuf},
    sync::{Arc, Mutex},
};

use anyhow::{Context, Result};
use bevy_ecs::prelude::Resource;

use crate::{evaluation::metrics::ImageError, image::write_atomically, model::LogRow};

/// The log's columns.
pub const LOG_COLUMNS: [&str; 10] = [
    "step",
    "pass",
    "spp",
    "seconds",
    "file",
    "component",
    "relmse",
    "flip",
    "shadow_error",
    "caustic_error",
];

/// The fields of a row: `step` (a number, or `final`), pass, spp, seconds, file, component and
/// the errors against the reference (empty without one).
pub fn record(
    step: &str,
    (pass, spp, seconds): (u32, u32, f64),
    file: &str,
    component: &str,
    error: &ImageError,
) -> Vec<String> {
    let e = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6e}"));
    vec![
        step.to_string(),
        pass.to_string(),
        spp.to_string(),
        format!("{seconds:.6}"),
        file.to_string(),
        component.to_string(),
        e(error.relmse),
        e(error.flip),
        e(error.features[0]),
        e(error.features[1]),
    ]
}

/// The fields of an intermediate's row.
pub fn row_record(row: &LogRow) -> Vec<String> {
    record(
        &row.step.to_string(),
        (row.pass, row.spp, row.seconds),
        &row.file,
        &row.component,
        &row.error,
    )
}

/// One CSV record as its bytes (quoted where needed, `\n`-terminated).
fn encode(fields: &[String]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.write_record(fields)?;
    w.into_inner().context("cannot format a CSV row")
}

/// An open log: appends rows.
pub struct LogFile {
    path: PathBuf,
    file: File,
}

impl LogFile {
    /// Creates (or replaces) `path` holding the header only, atomically, and opens it for
    /// appending.
    pub fn create(path: &Path) -> Result<Self> {
        let header: Vec<String> = LOG_COLUMNS.iter().map(|c| c.to_string()).collect();
        let bytes = encode(&header)?;
        write_atomically(path, |tmp| {
            std::fs::write(tmp, &bytes).with_context(|| format!("cannot write {}", tmp.display()))
        })?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {} to append to it", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one row (with one write) and flushes it.
    pub fn append(&mut self, fields: &[String]) -> Result<()> {
        let bytes = encode(fields)?;
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("cannot append to {}", self.path.display()))
    }
}

/// The run's log, shared by the output systems and the writer thread.
#[derive(Resource, Clone)]
pub struct CsvLog(Arc<Mutex<LogFile>>);

impl CsvLog {
    /// Creates the log at `path` (see [`LogFile::create`]).
    pub fn create(path: &Path) -> Result<Self> {
        Ok(Self(Arc::new(Mutex::new(LogFile::create(path)?))))
    }

    /// Appends one row.
    pub fn append(&self, fields: &[String]) -> Result<()> {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .append(fields)
    }
}

/// A row to append once its image is written.
pub struct PendingRow {
    pub log: CsvLog,
    pub fields: Vec<String>,
}

impl PendingRow {
    pub fn append(self) -> Result<()> {
        self.log.append(&self.fields)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(path: &Path) -> Vec<Vec<String>> {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(path)
            .unwrap();
        r.records()
            .map(|r| r.unwrap().iter().map(str::to_string).collect())
            .collect()
    }

    /// The header at once, then every row as it is appended; a field with commas, quotes and
    /// a line break reads back as written.
    #[test]
    fn rows_are_readable_as_they_are_appended_and_keep_their_commas() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/run.csv");
        let log = CsvLog::create(&path).unwrap();
        assert_eq!(read(&path), [LOG_COLUMNS.map(String::from).to_vec()]);
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            format!("{}\n", LOG_COLUMNS.join(","))
        );
        let tricky = "12 caustic, object 3 \"glass\"\nsecond line";
        let row = record(
            "1",
            (1, 8, 0.25),
            "run.0001.exr",
            tricky,
            &ImageError::default(),
        );
        log.append(&row).unwrap();
        let rows = read(&path);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1], row);
        assert_eq!(rows[1][5], tricky);
        assert_eq!(rows[1][3], "0.250000");
        log.append(&record(
            "final",
            (1, 8, 0.3),
            "run.exr",
            "",
            &ImageError::default(),
        ))
        .unwrap();
        assert_eq!(read(&path).len(), 3);
        // No temporary left beside it.
        let names: Vec<_> = std::fs::read_dir(dir.path().join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["run.csv"]);
    }

    /// Plain fields are not quoted: a log without commas in it reads as before.
    #[test]
    fn plain_rows_are_not_quoted() {
        let error = ImageError {
            relmse: Some(0.5),
            ..Default::default()
        };
        let bytes = encode(&record(
            "3",
            (3, 4, 1.5),
            "a.0003.exr",
            "7 direct 12 px",
            &error,
        ))
        .unwrap();
        assert_eq!(
            String::from_utf8(bytes).unwrap(),
            "3,3,4,1.500000,a.0003.exr,7 direct 12 px,5.000000e-1,,,\n"
        );
    }
}
