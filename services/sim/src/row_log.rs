//! A per-tick CSV file (`truth.csv`, `estimates.csv`) written by its own thread. The tick loop
//! hands each row over a bounded channel whose slots are allocated once, at creation, and does
//! not wait for the disk. Written in the loop, the 1 MiB buffered `write()` of the truth log
//! could block it for a large part of a second while another job wrote to the same disk
//! (dirty-page throttling), stalling the simulated motors and IMU as no real hardware stalls;
//! restarts measured beside such a job then took up to 0.25 s (docs/FAULTS.md, 2026-12-22).

use serde::Serialize;
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

/// Rows the channel holds (16 s of ticks at 500 Hz) before the loop would wait for the writer.
const ROWS_IN_FLIGHT: usize = 8192;

/// The rows of one CSV file, written in order by a writer thread; nothing is dropped.
pub struct RowLog<R: Serialize + Send + 'static> {
    tx: Option<SyncSender<R>>,
    writer: Option<JoinHandle<csv::Result<()>>>,
    /// Rows for which the loop had to wait (the channel was full): 0 unless the disk fell
    /// behind by more than [`ROWS_IN_FLIGHT`] rows.
    waits: u64,
}

impl<R: Serialize + Send + 'static> RowLog<R> {
    /// Creates `path` (the header comes with the first row) and starts its writer thread,
    /// under the normal scheduler even in a SCHED_FIFO process.
    pub fn create(path: &std::path::Path) -> csv::Result<RowLog<R>> {
        let mut w = crate::csv_rows::writer(path)?;
        let (tx, rx) = sync_channel::<R>(ROWS_IN_FLIGHT);
        let writer = std::thread::Builder::new()
            .name("row_log".into())
            .spawn(move || {
                if let Err(e) = sd_runtime::realtime::make_current_thread_normal() {
                    tracing::warn!("log writer keeps the loop's scheduling: {e}");
                }
                for row in rx {
                    w.serialize(row)?;
                }
                w.flush()?;
                Ok(())
            })?;
        Ok(RowLog {
            tx: Some(tx),
            writer: Some(writer),
            waits: 0,
        })
    }

    /// Hands `row` to the writer; waits (counted) only when the channel is full. An error is
    /// the writer's own (a full disk), returned once it has stopped.
    pub fn push(&mut self, row: R) -> csv::Result<()> {
        let Some(tx) = &self.tx else {
            return Err(stopped());
        };
        match tx.try_send(row) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(row)) => {
                self.waits += 1;
                if tx.send(row).is_ok() {
                    Ok(())
                } else {
                    Err(self.writer_error())
                }
            }
            Err(TrySendError::Disconnected(_)) => Err(self.writer_error()),
        }
    }

    /// Ends the file: every row pushed is written and flushed. Returns the loop's waits.
    pub fn finish(mut self) -> csv::Result<u64> {
        self.tx = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => result.map(|()| self.waits),
            Some(Err(_)) => Err(panicked()),
            None => Err(stopped()),
        }
    }

    /// The stopped writer's error (it only stops early on one).
    fn writer_error(&mut self) -> csv::Error {
        self.tx = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => panicked(),
            _ => stopped(),
        }
    }
}

fn stopped() -> csv::Error {
    std::io::Error::other("the log writer has stopped").into()
}

fn panicked() -> csv::Error {
    std::io::Error::other("the log writer panicked").into()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[derive(Serialize, Clone, Copy)]
    struct Row {
        tick: u64,
        x_m: f64,
    }

    #[test]
    fn every_row_is_written_in_order_beyond_the_channels_capacity() {
        let dir = std::env::temp_dir().join(format!("sd_rowlog_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.csv");
        let mut log = RowLog::create(&path).unwrap();
        let n = ROWS_IN_FLIGHT as u64 * 3;
        for tick in 0..n {
            log.push(Row {
                tick,
                x_m: tick as f64 * 0.5,
            })
            .unwrap();
        }
        log.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("tick,x_m"));
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len() as u64, n);
        for (k, line) in rows.iter().enumerate() {
            let (tick, x) = line.split_once(',').unwrap();
            assert_eq!(tick.parse::<usize>().unwrap(), k, "{line}");
            assert_eq!(x.parse::<f64>().unwrap(), k as f64 * 0.5, "{line}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_that_cannot_be_created_is_an_error_at_creation() {
        let r = RowLog::<Row>::create(std::path::Path::new("/nonexistent_dir_sd/rows.csv"));
        assert!(r.is_err());
    }
}
