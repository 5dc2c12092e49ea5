//! The replay source: reads a recording directory frame by frame, as the
//! cameras would deliver it. A frame that cannot be read (missing,
//! truncated, wrong size, wrong format) is reported with its file name and
//! skipped; the next frames still come.

use super::pace::{Pace, MAX_GAP};
use crate::frame::{FramePair, RgbFrame, TofFrame};
use crate::recording::{self, FrameEntry, Layout, RecordingError, RecordingMeta};
use std::path::Path;
use std::time::Instant;

pub struct ReplaySource {
    layout: Layout,
    meta: RecordingMeta,
    /// The same, shared with every pair.
    shared_meta: std::sync::Arc<RecordingMeta>,
    entries: Vec<FrameEntry>,
    next: usize,
    /// Pace frames by their recorded timestamps.
    realtime: bool,
    loop_forever: bool,
    pace: Pace,
    passes: u64,
    /// Frames read whole in the current pass: a loop over a recording none
    /// of whose frames can be read must end, not spin.
    good_in_pass: u64,
}

impl ReplaySource {
    pub fn open(root: &Path, realtime: bool, loop_forever: bool) -> Result<Self, RecordingError> {
        let layout = Layout::new(root);
        if !root.is_dir() {
            return Err(RecordingError::invalid(root, "no such recording directory (it should hold recording.toml, frames.csv, rgb/ and tof/)"));
        }
        let meta = recording::read_meta(&layout)?;
        let entries = recording::read_frames_csv(&layout)?;
        if entries.is_empty() {
            return Err(RecordingError::invalid(
                &layout.frames_csv(),
                "lists no frames",
            ));
        }
        Ok(ReplaySource {
            layout,
            shared_meta: std::sync::Arc::new(meta.clone()),
            meta,
            entries,
            next: 0,
            realtime,
            loop_forever,
            pace: Pace::default(),
            passes: 0,
            good_in_pass: 0,
        })
    }

    pub fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The frames `frames.csv` lists.
    pub fn entries(&self) -> &[FrameEntry] {
        &self.entries
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Reads one listed frame pair from disk.
    pub fn read(&self, entry: &FrameEntry) -> Result<FramePair, RecordingError> {
        let image = recording::read_rgb_png(&self.layout.rgb(entry.index), &self.meta.rgb)?;
        let raw = recording::read_tof_png(&self.layout.tof(entry.index), &self.meta.tof)?;
        let sequence = self.passes * self.entries.len() as u64 + entry.index;
        Ok(FramePair {
            index: sequence,
            rgb: RgbFrame {
                frame_id: entry.index,
                ts_ns: entry.rgb_ts_ns,
                image,
            },
            tof: TofFrame {
                frame_id: entry.index,
                ts_ns: entry.tof_ts_ns,
                width: self.meta.tof.camera.width,
                height: self.meta.tof.camera.height,
                raw,
                scale: self.meta.tof.scale(),
            },
            arrived: Instant::now(),
            meta: self.shared_meta.clone(),
        })
    }

    /// Waits until `entry` is due; true when stopped meanwhile.
    fn wait_for(&mut self, entry: &FrameEntry, stop: &super::Stop) -> bool {
        let now = Instant::now();
        let due = self.pace.due(entry.rgb_ts_ns.max(entry.tof_ts_ns), now);
        if let Some(asked) = due.shortened_from {
            tracing::warn!(
                "frame {}: stamped {:.1} s after the previous pace; waiting {} s instead",
                entry.index,
                asked.as_secs_f64(),
                MAX_GAP.as_secs()
            );
        }
        due.at > now && stop.sleep(due.at - now)
    }
}

impl super::Source for ReplaySource {
    fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    fn next_pair(&mut self, stop: &super::Stop) -> Option<Result<FramePair, super::SourceError>> {
        if self.next >= self.entries.len() {
            if !self.loop_forever {
                return None;
            }
            if self.good_in_pass == 0 {
                tracing::error!(
                    "{}: none of the {} frames could be read in a whole pass; the loop stops",
                    self.layout.root.display(),
                    self.entries.len()
                );
                return None;
            }
            self.good_in_pass = 0;
            self.next = 0;
            self.passes += 1;
            let ts = |e: &FrameEntry| e.rgb_ts_ns.max(e.tof_ts_ns);
            let last = &self.entries[self.entries.len() - 1];
            self.pace
                .next_pass(ts(&self.entries[0]), ts(last), self.entries.len());
        }
        let entry = self.entries[self.next];
        self.next += 1;
        if self.realtime && self.wait_for(&entry, stop) {
            return None;
        }
        let pair = self.read(&entry);
        self.good_in_pass += u64::from(pair.is_ok());
        Some(pair.map_err(|e| super::SourceError::Frame {
            index: entry.index,
            source: e.into(),
        }))
    }

    fn is_live(&self) -> bool {
        self.realtime
    }

    fn expected_frames(&self) -> Option<u64> {
        (!self.loop_forever).then_some(self.entries.len() as u64)
    }
}
