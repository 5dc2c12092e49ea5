//! The replay source: reads a recording directory frame by frame, as the
//! cameras would deliver it. A frame that cannot be read (missing,
//! truncated, wrong size, wrong format) is reported with its file name and
//! skipped; the next frames still come.

use crate::frame::{FramePair, RgbFrame, TofFrame};
use crate::recording::{self, FrameEntry, Layout, RecordingError, RecordingMeta};
use std::path::Path;
use std::time::{Duration, Instant};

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
    /// Wall-clock start and first timestamp of the current pass.
    pace: Option<(Instant, u64)>,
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
            pace: None,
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
                width: self.meta.tof.width,
                height: self.meta.tof.height,
                raw,
                scale: self.meta.tof.scale(),
            },
            arrived: Instant::now(),
            meta: self.shared_meta.clone(),
        })
    }

    /// Waits until `entry` is due; true when stopped meanwhile. A gap
    /// longer than `MAX_GAP` in the timestamps (a clock jump, a paused
    /// recording) is shortened to it, with a warning.
    fn wait_for(&mut self, entry: &FrameEntry, stop: &super::Stop) -> bool {
        let ts = entry.rgb_ts_ns.max(entry.tof_ts_ns);
        let (start, first) = *self.pace.get_or_insert((Instant::now(), ts));
        let mut due = start + Duration::from_nanos(ts.saturating_sub(first));
        let now = Instant::now();
        if due > now + MAX_GAP {
            tracing::warn!(
                "frame {}: stamped {:.1} s after the previous pace; waiting {} s instead",
                entry.index,
                (due - now).as_secs_f64(),
                MAX_GAP.as_secs()
            );
            // Re-anchor the pace so later frames keep their spacing.
            self.pace = Some((now + MAX_GAP, ts));
            due = now + MAX_GAP;
        }
        due > now && stop.sleep(due - now)
    }
}

/// The longest wait between two replayed frames.
const MAX_GAP: Duration = Duration::from_secs(10);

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
            // The next pass starts one mean frame period after the last
            // frame, as a camera would deliver it, not at once.
            let ts = |e: &FrameEntry| e.rgb_ts_ns.max(e.tof_ts_ns);
            let (first, last) = (
                ts(&self.entries[0]),
                ts(&self.entries[self.entries.len() - 1]),
            );
            let period = last.saturating_sub(first) / (self.entries.len() as u64 - 1).max(1);
            self.pace = self.pace.map(|(start, _)| {
                (
                    start + Duration::from_nanos(last.saturating_sub(first) + period),
                    first,
                )
            });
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
            msg: crate::errors::chain(&e),
        }))
    }

    fn is_live(&self) -> bool {
        self.realtime
    }

    fn expected_frames(&self) -> Option<u64> {
        (!self.loop_forever).then_some(self.entries.len() as u64)
    }
}
