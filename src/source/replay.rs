//! The replay source: reads a recording directory frame by frame, as the
//! cameras would deliver it. A frame that cannot be read (missing,
//! truncated, wrong size, wrong format) is reported with its file name and
//! skipped; the next frames still come. In real time it keeps, as the
//! camera source does, only the newest pair that has come due: pairs that
//! came due while the pipeline was busy are passed over (counted as
//! dropped), and none waits in a queue growing stale.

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
    /// Whether any frame was ever read whole, and how many were read
    /// (whole or not) in the current pass: a loop over a recording none of
    /// whose frames can be read must end, not spin, but a pass whose frames
    /// were all passed over says nothing about whether they can be read.
    ever_good: bool,
    read_in_pass: u64,
    /// Pairs passed over in real time for a newer one (`holds_latest`).
    passed_over: u64,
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
            ever_good: false,
            read_in_pass: 0,
            passed_over: 0,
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
    /// When `entry` is due, warning when a long gap was shortened.
    fn due(&mut self, entry: &FrameEntry, now: Instant) -> Instant {
        let due = self.pace.due(ts(entry), now);
        if let Some(asked) = due.shortened_from {
            tracing::warn!(
                "frame {}: stamped {:.1} s after the previous pace; waiting {} s instead",
                entry.index,
                asked.as_secs_f64(),
                MAX_GAP.as_secs()
            );
        }
        due.at
    }

    /// The entry after the current one and when it is due, the next pass's
    /// first in a loop; without moving on.
    fn peek_due(&self, now: Instant) -> Option<Instant> {
        let mut pace = self.pace;
        let entry = match self.entries.get(self.next) {
            Some(e) => e,
            None if self.loop_forever => {
                next_pass(&mut pace, &self.entries);
                &self.entries[0]
            }
            None => return None,
        };
        Some(pace.due(ts(entry), now).at)
    }

    /// The next entry, starting another pass at the end of a loop; `None`
    /// at the end, or when a whole pass read nothing and nothing ever was.
    fn take_entry(&mut self) -> Option<FrameEntry> {
        if self.next >= self.entries.len() {
            if !self.loop_forever {
                return None;
            }
            if self.read_in_pass > 0 && !self.ever_good {
                tracing::error!(
                    "{}: none of the {} frames could be read in a whole pass; the loop stops",
                    self.layout.root.display(),
                    self.entries.len()
                );
                return None;
            }
            self.read_in_pass = 0;
            self.next = 0;
            self.passes += 1;
            next_pass(&mut self.pace, &self.entries);
        }
        self.next += 1;
        Some(self.entries[self.next - 1])
    }

    /// In real time: waits until the newest due entry (or the next one to
    /// come due), passing over older due ones as a camera's newest-frame
    /// slot does; how long the chosen one has been due. `None`: stopped,
    /// or the recording ended.
    fn newest_due(
        &mut self,
        mut entry: FrameEntry,
        stop: &super::Stop,
    ) -> Option<(FrameEntry, std::time::Duration)> {
        loop {
            let now = Instant::now();
            let due = self.due(&entry, now);
            if due > now {
                return (!stop.sleep(due - now)).then_some((entry, Default::default()));
            }
            // Only a later pair replaces it: a loop of one frame, or of
            // frames stamped alike, comes due all at once and has none.
            match self.peek_due(now) {
                Some(later) if later <= now && later > due => {
                    self.passed_over += 1;
                    entry = self.take_entry()?;
                }
                _ => return Some((entry, now - due)),
            }
        }
    }
}

/// Moves `pace` on to another pass over `entries`.
fn next_pass(pace: &mut Pace, entries: &[FrameEntry]) {
    let last = &entries[entries.len() - 1];
    pace.next_pass(ts(&entries[0]), ts(last), entries.len());
}

/// The later of an entry's two timestamps: when its pair is complete.
fn ts(e: &FrameEntry) -> u64 {
    e.rgb_ts_ns.max(e.tof_ts_ns)
}

impl super::Source for ReplaySource {
    fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    fn next_pair(&mut self, stop: &super::Stop) -> Option<Result<FramePair, super::SourceError>> {
        let mut entry = self.take_entry()?;
        // A camera's pair arrives when it is due, and waits in the slot
        // until the pipeline takes it: that wait is the pair's latency too
        // (reading the files is not: it stands for the network's transfer).
        let mut waited = std::time::Duration::ZERO;
        if self.realtime {
            (entry, waited) = self.newest_due(entry, stop)?;
        }
        let pair = self.read(&entry).map(|mut p| {
            p.arrived = p.arrived.checked_sub(waited).unwrap_or(p.arrived);
            p
        });
        self.read_in_pass += 1;
        self.ever_good |= pair.is_ok();
        Some(pair.map_err(|e| super::SourceError::Frame {
            index: entry.index,
            source: e.into(),
        }))
    }

    fn is_live(&self) -> bool {
        self.realtime
    }

    fn holds_latest(&self) -> bool {
        self.realtime
    }

    fn dropped(&self) -> u64 {
        self.passed_over
    }

    fn expected_frames(&self) -> Option<u64> {
        (!self.loop_forever).then_some(self.entries.len() as u64)
    }
}
