//! Intermediates written off the critical path (the Output stage's writer thread).
//!
//! Encoding an EXR and a PNG after every component costs as much as rendering a small one. The
//! output systems hand their files to [`ImageWriter`], a thread that encodes and writes them
//! (atomically, like every output) while the next component renders; the Finish schedule's
//! [`flush_writer`] waits for it, moves its errors into [`OutputErrors`] and books what it
//! cost in [`WriterReport`], which the run's summary prints. A bounded queue makes the render
//! wait when the writer falls behind, so memory stays bounded. An intermediate's row of the CSV
//! log goes with it and is appended once the image is written ([`crate::systems::csv_log`]).

use std::{
    path::{Path, PathBuf},
    sync::mpsc::{Receiver, SyncSender, sync_channel},
    thread::JoinHandle,
    time::{Duration, Instant},
};

use bevy_ecs::{prelude::*, system::SystemParam};
use glam::Vec3;

use crate::{
    evaluation::pictures::Picture,
    image::{ChannelImage, Display, write_exr, write_png, write_png_rgb8},
    model::LogRow,
    model::stages::{OutputErrors, PipelineSystems},
    systems::csv_log::{CsvLog, PendingRow, row_record},
};

/// One file (or pair) to write.
pub enum WriteJob {
    /// `<path>.exr` with its channels and `<path>.png` of `rgb` through `display`, then its
    /// row of the log.
    ImagePair {
        exr: PathBuf,
        image: ChannelImage,
        rgb: Vec<Vec3>,
        display: Display,
        row: Option<PendingRow>,
    },
    /// A row of the log (the final image's, after the intermediates' rows).
    Row(PendingRow),
    /// An 8-bit RGB picture.
    Png {
        path: PathBuf,
        width: usize,
        height: usize,
        bytes: Vec<u8>,
    },
    /// An 8-bit RGB picture drawn on the writer thread (a region highlight, a threshold map).
    Picture {
        path: PathBuf,
        draw: Box<dyn FnOnce() -> Picture + Send>,
    },
}

impl WriteJob {
    fn write(self) -> anyhow::Result<usize> {
        match self {
            Self::ImagePair {
                exr,
                image,
                rgb,
                display,
                row,
            } => {
                write_image_pair(&exr, &image, &rgb, &display)?;
                // Only once the image is on disk does the log name it.
                row.map_or(Ok(()), PendingRow::append)?;
                Ok(2)
            }
            Self::Row(row) => row.append().map(|()| 0),
            Self::Png {
                path,
                width,
                height,
                bytes,
            } => write_png_rgb8(&path, width, height, &bytes).map(|()| 1),
            Self::Picture { path, draw } => {
                let p = draw();
                write_png_rgb8(&path, p.width, p.height, &p.bytes).map(|()| 1)
            }
        }
    }
}

/// Writes `exr` and, beside it, its PNG (`rgb` through `display`).
pub fn write_image_pair(
    exr: &Path,
    img: &ChannelImage,
    rgb: &[Vec3],
    display: &Display,
) -> anyhow::Result<()> {
    write_exr(exr, img)?;
    write_png(
        &exr.with_extension("png"),
        img.width,
        img.height,
        rgb,
        display,
    )
}

/// What writing the intermediates cost.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct WriterReport {
    /// Files written.
    pub files: usize,
    /// Time the writer thread spent encoding and writing.
    pub busy: Duration,
    /// Time the render waited for a full queue to drain (and for the end of the writing, at
    /// the end of the run).
    pub waited: Duration,
}

/// Jobs waiting for the writer before the render waits for it.
pub const QUEUE: usize = 4;

/// The writer thread and its queue.
#[derive(Resource)]
pub struct ImageWriter {
    queue: Option<SyncSender<WriteJob>>,
    thread: Option<JoinHandle<(WriterReport, Vec<String>)>>,
    waited: Duration,
}

impl ImageWriter {
    pub fn spawn() -> Self {
        let (queue, jobs) = sync_channel(QUEUE);
        let thread = std::thread::Builder::new()
            .name("glimpse-writer".into())
            .spawn(move || drain(jobs))
            .expect("the writer thread starts");
        Self {
            queue: Some(queue),
            thread: Some(thread),
            waited: Duration::ZERO,
        }
    }

    /// Queues `job`, waiting while the queue is full.
    pub fn send(&mut self, job: WriteJob) {
        let t0 = Instant::now();
        let queue = self
            .queue
            .as_ref()
            .expect("the writer is open until flushed");
        // The thread only ends when the queue closes, so the send cannot fail.
        queue.send(job).expect("the writer thread is running");
        self.waited += t0.elapsed();
    }

    /// Closes the queue and waits for every queued file.
    pub fn finish(&mut self) -> (WriterReport, Vec<String>) {
        let t0 = Instant::now();
        self.queue = None;
        let Some(thread) = self.thread.take() else {
            return (WriterReport::default(), Vec::new());
        };
        let (mut report, errors) = match thread.join() {
            Ok(r) => r,
            Err(_) => (
                WriterReport::default(),
                vec!["the intermediate writer thread panicked".to_string()],
            ),
        };
        report.waited = self.waited + t0.elapsed();
        (report, errors)
    }
}

impl Drop for ImageWriter {
    /// A run that ends early still finishes (or, atomically, leaves out) every queued file.
    fn drop(&mut self) {
        self.finish();
    }
}

fn drain(jobs: Receiver<WriteJob>) -> (WriterReport, Vec<String>) {
    let mut report = WriterReport::default();
    let mut errors = Vec::new();
    for job in jobs {
        let t0 = Instant::now();
        match job.write() {
            Ok(n) => report.files += n,
            Err(e) => errors.push(format!("{e:#}")),
        }
        report.busy += t0.elapsed();
    }
    (report, errors)
}

/// Queues `job` on the run's writer, or writes it here when the run has none (a pipeline
/// built without one); errors go to `errors` either way.
pub fn write(writer: Option<&mut ImageWriter>, errors: &mut OutputErrors, job: WriteJob) {
    match writer {
        Some(w) => w.send(job),
        None => {
            if let Err(e) = job.write() {
                errors.0.push(format!("{e:#}"));
            }
        }
    }
}

/// The file name of `path`, as the log names it.
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Where an output system's images and their log rows go: the run's writer thread (when it
/// has one; else they are written in place), the CSV log (when the run writes one) and the
/// errors to report.
#[derive(SystemParam)]
pub struct ImageOutput<'w> {
    writer: Option<ResMut<'w, ImageWriter>>,
    log: Option<Res<'w, CsvLog>>,
    pub errors: ResMut<'w, OutputErrors>,
}

impl ImageOutput<'_> {
    /// Queues `<exr>` and its PNG (through `display`) as one job (see [`write`]), and after
    /// them `row` of the log.
    pub fn image_pair(
        &mut self,
        exr: PathBuf,
        image: ChannelImage,
        rgb: Vec<Vec3>,
        display: Display,
        row: &LogRow,
    ) {
        let row = self.log.as_deref().map(|log| PendingRow {
            log: log.clone(),
            fields: row_record(row),
        });
        write(
            self.writer.as_deref_mut(),
            &mut self.errors,
            WriteJob::ImagePair {
                exr,
                image,
                rgb,
                display,
                row,
            },
        );
    }

    /// Appends `fields` to the log, behind every row queued before.
    pub fn row(&mut self, fields: Vec<String>) {
        let Some(log) = self.log.as_deref() else {
            return;
        };
        let row = WriteJob::Row(PendingRow {
            log: log.clone(),
            fields,
        });
        write(self.writer.as_deref_mut(), &mut self.errors, row);
    }
}

/// The finish schedule's part: wait for the queued files before anything reports.
pub fn add_finish_systems(finish: &mut Schedule) {
    finish.add_systems(
        flush_writer
            .run_if(resource_exists::<ImageWriter>)
            .in_set(PipelineSystems::Output),
    );
}

/// Waits for the writer thread, books its errors and its cost.
pub fn flush_writer(
    mut commands: Commands,
    mut writer: ResMut<ImageWriter>,
    mut errors: ResMut<OutputErrors>,
) {
    let (report, failed) = writer.finish();
    errors.0.extend(failed);
    commands.insert_resource(report);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every queued file is on disk after `finish`, under its own name, none left half-written,
    /// and a failing write is reported, not lost.
    #[test]
    fn queued_files_are_written_and_failures_reported() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = ImageWriter::spawn();
        for i in 0..10 {
            w.send(WriteJob::Png {
                path: dir.path().join(format!("p{i}.png")),
                width: 2,
                height: 1,
                bytes: vec![255; 6],
            });
        }
        w.send(WriteJob::Png {
            // Under a file, not a directory: no write can succeed.
            path: dir.path().join("p0.png/x.png"),
            width: 1,
            height: 1,
            bytes: vec![0; 3],
        });
        let (report, errors) = w.finish();
        assert_eq!(report.files, 10);
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(errors[0].contains("p0.png"), "{errors:?}");
        let mut names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        let mut want: Vec<String> = (0..10).map(|i| format!("p{i}.png")).collect();
        want.sort();
        assert_eq!(names, want);
    }
}
