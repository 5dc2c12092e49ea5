//! Stand-ins for the Triton and the Helios2 on a network address: Aravis'
//! own fake GigE Vision camera (a real protocol peer: discovery, GVCP
//! control, GVSP streaming, packet loss), described by oresight's GenICam
//! XML (`triton.xml`, `helios2.xml`) and filled frame by frame from a
//! recording. `oresight simulate camera` serves one; the camera tests run
//! two inside a private network namespace.
//!
//! Frame choice: the fake camera emits frames on multiples of its frame
//! period in wall-clock time (its first frame of an acquisition is held
//! until one, `on_tick`), so two fake cameras at one rate emit together.
//! Each buffer is filled with recording frame `(nearest tick) mod n`, which
//! gives both cameras the same recording index at the same tick: a
//! daemon that pairs them by time pairs the recording's own pairs.

use crate::bayer;
use crate::recording::{self, Layout, RecordingMeta, RgbPixelFormat};
use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// GenICam pixel format codes the fake cameras serve (PFNC; the Helios2's
/// Coord3D_ABCY16 is LUCID's own code with 64 bits per pixel).
pub const PFNC_BAYER_RG8: u32 = 0x0108_0009;
pub const PFNC_RGB8: u32 = 0x0218_0014;
pub const PFNC_COORD3D_ABCY16: u32 = 0x8240_0403;

/// Register addresses of `triton.xml` / `helios2.xml` that the server writes.
mod reg {
    pub const VENDOR: u32 = 0x48;
    pub const MODEL: u32 = 0x68;
    pub const WIDTH: u32 = 0x100;
    pub const HEIGHT: u32 = 0x104;
    pub const SENSOR_HEIGHT: u32 = 0x118;
    pub const SENSOR_WIDTH: u32 = 0x11c;
    pub const PIXEL_FORMAT: u32 = 0x128;
    pub const FRAME_PERIOD_US: u32 = 0x138;
    pub const PACKET_SIZE: u32 = 0xd04;
    pub const OPERATING_MODE: u32 = 0x1100;
    pub const COORDINATE_SCALE: u32 = 0x1110;
    pub const COORDINATE_OFFSET: u32 = 0x1120;
    pub const INVALID_VALUE: u32 = 0x1130;
    pub const CALIB_FOCAL_X: u32 = 0x1200;
    pub const LENS_DISTORTION: u32 = 0x1250;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FakeKind {
    Triton,
    Helios2,
}

impl FakeKind {
    fn xml(self) -> &'static str {
        match self {
            FakeKind::Triton => include_str!("triton.xml"),
            FakeKind::Helios2 => include_str!("helios2.xml"),
        }
    }

    pub fn model(self) -> &'static str {
        match self {
            FakeKind::Triton => "TRI032S-CC",
            FakeKind::Helios2 => "HTP003S-001",
        }
    }

    fn default_fps(self) -> f64 {
        match self {
            FakeKind::Triton => 35.0,
            FakeKind::Helios2 => 30.0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FakeCameraError {
    #[error(transparent)]
    Recording(#[from] recording::RecordingError),
    #[error("{path}: cannot write the GenICam description")]
    Xml {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("serial {0:?}: a GigE Vision serial number has at most 15 characters")]
    Serial(String),
    #[error("cannot serve a fake camera on {address}: Aravis refused (is the address configured on an interface, and port 3956 free?)")]
    Start { address: String },
}

/// What one fake camera serves and where.
#[derive(Clone, Debug)]
pub struct FakeCameraOptions {
    pub kind: FakeKind,
    /// Interface name or IPv4 address to answer on (127.0.0.1, 127.0.0.2 ...).
    pub address: String,
    pub serial: String,
    /// Share of stream packets dropped on purpose (Aravis' `-r`), 0..1.
    pub lost_ratio: f64,
}

/// The frames of one camera, in the bytes the camera sends for each pixel
/// format it offers.
struct FillData {
    /// (PFNC code, one byte vector per recording frame).
    formats: Vec<(u32, Vec<Vec<u8>>)>,
    camera: *mut aravis_sys::ArvFakeCamera,
    filled: AtomicU64,
    mismatched: AtomicU64,
}

/// A running fake camera; it stops answering when dropped.
pub struct FakeCamera {
    /// `None` only while dropping.
    gv: Option<aravis::GvFakeCamera>,
    fill: *mut FillData,
    pub kind: FakeKind,
    pub frames: usize,
}

// The fill data is only read by Aravis' streaming thread and freed after the
// GvFakeCamera (and its thread) is gone.
unsafe impl Send for FakeCamera {}

/// Per frame: its id and its image bytes (one buffer per part).
type FrameBytes = Vec<(u32, Vec<Vec<u8>>)>;

/// Frame bytes of a recording for one camera kind.
fn load_frames(
    kind: FakeKind,
    root: &Path,
) -> Result<(RecordingMeta, FrameBytes), FakeCameraError> {
    let layout = Layout::new(root);
    let meta = recording::read_meta(&layout)?;
    let entries = recording::read_frames_csv(&layout)?;
    match kind {
        FakeKind::Triton => {
            let (mut mosaics, mut rgbs) = (Vec::new(), Vec::new());
            for e in &entries {
                let path = layout.rgb(e.index);
                let rgb = recording::read_rgb_png(&path, &meta.rgb)?;
                let mosaic = match meta.rgb.pixel_format {
                    // The recorded mosaic itself, so a recording served and
                    // recorded again is the same bytes.
                    RgbPixelFormat::BayerRG8 => recording::read_bayer_png(&path, &meta.rgb)?,
                    RgbPixelFormat::RGB8 => bayer::mosaic_rg8(&rgb),
                };
                mosaics.push(mosaic.into_raw());
                rgbs.push(rgb.into_raw());
            }
            Ok((meta, vec![(PFNC_BAYER_RG8, mosaics), (PFNC_RGB8, rgbs)]))
        }
        FakeKind::Helios2 => {
            let mut frames = Vec::new();
            for e in &entries {
                let raw = recording::read_tof_png(&layout.tof(e.index), &meta.tof)?;
                // GigE Vision sends 16-bit components little-endian.
                frames.push(
                    raw.iter()
                        .flat_map(|p| p.iter().flat_map(|c| c.to_le_bytes()))
                        .collect(),
                );
            }
            Ok((meta, vec![(PFNC_COORD3D_ABCY16, frames)]))
        }
    }
}

unsafe extern "C" fn fill_from_recording(
    buffer: *mut aravis_sys::ArvBuffer,
    data: *mut c_void,
    _exposure_us: u32,
    _gain: u32,
    pixel_format: aravis_sys::ArvPixelFormat,
) {
    let fill = &*(data as *const FillData);
    let mut size = 0usize;
    let dst = aravis_sys::arv_buffer_get_data(buffer, &mut size);
    let w = aravis_sys::arv_buffer_get_image_width(buffer).max(0) as usize;
    let h = aravis_sys::arv_buffer_get_image_height(buffer).max(0) as usize;
    // The fake camera allocated exactly width * height * bpp before calling.
    let payload = w * h * ((pixel_format >> 16) & 0xff) as usize / 8;
    if dst.is_null() || payload == 0 {
        return;
    }
    let out = std::slice::from_raw_parts_mut(dst, payload);
    let mut period_us = 0u32;
    aravis_sys::arv_fake_camera_read_register(fill.camera, reg::FRAME_PERIOD_US, &mut period_us);
    let p = u64::from(period_us.max(1));
    let ts_us = on_tick(buffer, p);
    let frames = fill.formats.iter().find(|(code, _)| *code == pixel_format);
    match frames {
        Some((_, frames)) if !frames.is_empty() => {
            let k = ((ts_us + p / 2) / p) as usize % frames.len();
            let src = &frames[k];
            if src.len() == out.len() {
                out.copy_from_slice(src);
            } else {
                // A region other than the recording's: black, counted.
                out.fill(0);
                fill.mismatched.fetch_add(1, Ordering::Relaxed);
            }
        }
        _ => {
            out.fill(0);
            fill.mismatched.fetch_add(1, Ordering::Relaxed);
        }
    }
    fill.filled.fetch_add(1, Ordering::Relaxed);
}

/// The buffer's time in microseconds, on a tick of the period `p_us`.
///
/// Aravis' fake camera sends the frames of an acquisition on the ticks of
/// its period, except the first: that one goes when its idle wait ends, at
/// any phase, so the two fakes' first frames could straddle the middle
/// between two ticks and serve different recording frames to one pair. A
/// frame more than a quarter period off its tick waits here for the next
/// one and is stamped then: every frame a daemon can pair, by the cameras'
/// clocks or by arrival, is the same recording frame from both fakes.
unsafe fn on_tick(buffer: *mut aravis_sys::ArvBuffer, p_us: u64) -> u64 {
    let ts_us = aravis_sys::arv_buffer_get_timestamp(buffer) / 1000;
    let phase = ts_us % p_us;
    if phase.min(p_us - phase) <= p_us / 4 {
        return ts_us;
    }
    std::thread::sleep(std::time::Duration::from_micros(p_us - phase));
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    aravis_sys::arv_buffer_set_timestamp(buffer, now_ns);
    aravis_sys::arv_buffer_set_system_timestamp(buffer, now_ns);
    now_ns / 1000
}

fn write_bytes(cam: *mut aravis_sys::ArvFakeCamera, address: u32, bytes: &[u8]) {
    let mut b = bytes.to_vec();
    unsafe {
        aravis_sys::arv_fake_camera_write_memory(
            cam,
            address,
            b.len() as u32,
            b.as_mut_ptr() as *mut c_void,
        );
    }
}

fn write_string(cam: *mut aravis_sys::ArvFakeCamera, address: u32, s: &str) {
    let mut b = s.as_bytes().to_vec();
    b.resize(32, 0);
    write_bytes(cam, address, &b);
}

fn write_u32(cam: *mut aravis_sys::ArvFakeCamera, address: u32, v: u32) {
    write_bytes(cam, address, &v.to_be_bytes());
}

impl FakeCamera {
    /// Starts a fake camera answering on `opts.address`, serving `recording`.
    pub fn start(
        opts: &FakeCameraOptions,
        recording: &Path,
    ) -> Result<FakeCamera, FakeCameraError> {
        if opts.serial.len() > 15 {
            return Err(FakeCameraError::Serial(opts.serial.clone()));
        }
        let (meta, formats) = load_frames(opts.kind, recording)?;
        let frames = formats[0].1.len();
        let xml_path = std::env::temp_dir().join(format!(
            "oresight-fake-{}-{}-{}.xml",
            opts.kind.model(),
            opts.address.replace(['.', ':', '/'], "_"),
            std::process::id()
        ));
        std::fs::write(&xml_path, opts.kind.xml()).map_err(|source| FakeCameraError::Xml {
            path: xml_path.clone(),
            source,
        })?;
        let gv = aravis::GvFakeCamera::new_full(
            Some(&opts.address),
            Some(&opts.serial),
            Some(&xml_path.to_string_lossy()),
        );
        // Aravis reads the file whole while it builds the camera; removed
        // now, it cannot be left behind by a fake camera that is killed.
        let _ = std::fs::remove_file(&xml_path);
        use aravis::glib::translate::ToGlibPtr;
        let gv_ptr: *mut aravis_sys::ArvGvFakeCamera = gv.to_glib_none().0;
        let cam = unsafe { aravis_sys::arv_gv_fake_camera_get_fake_camera(gv_ptr) };
        if cam.is_null() || !gv.is_running() {
            return Err(FakeCameraError::Start {
                address: opts.address.clone(),
            });
        }
        let (w, h) = match opts.kind {
            FakeKind::Triton => (meta.rgb.camera.width, meta.rgb.camera.height),
            FakeKind::Helios2 => (meta.tof.camera.width, meta.tof.camera.height),
        };
        write_string(cam, reg::VENDOR, "Lucid Vision Labs");
        write_string(cam, reg::MODEL, opts.kind.model());
        for (r, v) in [
            (reg::SENSOR_WIDTH, w),
            (reg::SENSOR_HEIGHT, h),
            (reg::WIDTH, w),
            (reg::HEIGHT, h),
            (reg::PIXEL_FORMAT, formats[0].0),
            (reg::FRAME_PERIOD_US, (1e6 / opts.kind.default_fps()) as u32),
        ] {
            write_u32(cam, r, v);
        }
        if opts.kind == FakeKind::Helios2 {
            let t = &meta.tof;
            write_u32(cam, reg::OPERATING_MODE, 3);
            for i in 0..3 {
                write_bytes(
                    cam,
                    reg::COORDINATE_SCALE + 4 * i as u32,
                    &t.scale_mm[i].to_be_bytes(),
                );
                write_bytes(
                    cam,
                    reg::COORDINATE_OFFSET + 4 * i as u32,
                    &t.offset_mm[i].to_be_bytes(),
                );
            }
            write_bytes(
                cam,
                reg::INVALID_VALUE,
                &(t.invalid_raw as f32).to_be_bytes(),
            );
            // The factory calibration only where the recording has it: zeros
            // read as "not calibrated", so `calibrate` does not trust them.
            let f = t.calib_focal_length_px.unwrap_or([0.0; 2]);
            let c = t.calib_optical_center_px.unwrap_or([0.0; 2]);
            for (i, v) in [f[0], f[1], c[0], c[1]].into_iter().enumerate() {
                write_bytes(cam, reg::CALIB_FOCAL_X + 8 * i as u32, &v.to_be_bytes());
            }
            for (i, v) in t
                .calib_lens_distortion
                .unwrap_or([0.0; 5])
                .into_iter()
                .enumerate()
            {
                write_bytes(cam, reg::LENS_DISTORTION + 8 * i as u32, &v.to_be_bytes());
            }
        }
        let fill = Box::into_raw(Box::new(FillData {
            formats,
            camera: cam,
            filled: AtomicU64::new(0),
            mismatched: AtomicU64::new(0),
        }));
        unsafe {
            aravis_sys::arv_fake_camera_set_fill_pattern(
                cam,
                Some(fill_from_recording),
                fill as *mut c_void,
            );
        }
        if opts.lost_ratio > 0.0 {
            gv.set_gvsp_lost_ratio(opts.lost_ratio.clamp(0.0, 1.0));
        }
        Ok(FakeCamera {
            gv: Some(gv),
            fill,
            kind: opts.kind,
            frames,
        })
    }

    /// What the controlling host has set: (AcquisitionFrameRate,
    /// GevSCPSPacketSize, Width, Height). A daemon that reconnects must set
    /// them again on a restarted camera, which starts from its defaults.
    pub fn settings(&self) -> (f64, u32, u32, u32) {
        let cam = unsafe { &*self.fill }.camera;
        let r = |a: u32| {
            let mut v = 0u32;
            unsafe { aravis_sys::arv_fake_camera_read_register(cam, a, &mut v) };
            v
        };
        (
            1e6 / f64::from(r(reg::FRAME_PERIOD_US).max(1)),
            r(reg::PACKET_SIZE) & 0xffff,
            r(reg::WIDTH),
            r(reg::HEIGHT),
        )
    }

    /// Buffers filled so far, and how many of them had no matching frame
    /// (a pixel format or region the recording does not have).
    pub fn filled(&self) -> (u64, u64) {
        let f = unsafe { &*self.fill };
        (
            f.filled.load(Ordering::Relaxed),
            f.mismatched.load(Ordering::Relaxed),
        )
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        // Stop the streaming thread first: it is the only reader of `fill`.
        drop(self.gv.take());
        unsafe { drop(Box::from_raw(self.fill)) };
    }
}
