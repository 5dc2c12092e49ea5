//! One GigE Vision camera through Aravis: opening it (by IP address without
//! discovery, or by serial / device id), writing the configured settings,
//! reading back what the camera reports, and checking it is the camera the
//! config names. Every error names the camera and what was wrong.

use crate::config::{CameraRole, CameraSettings};
use aravis::glib;
use aravis::glib::prelude::*;
use aravis::prelude::*;
use gio::prelude::*;
use std::net::{Ipv4Addr, UdpSocket};

#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("{role} camera {id}: not found ({msg})")]
    NotFound {
        role: &'static str,
        id: String,
        msg: String,
    },
    #[error("{role} camera {id}: cannot set {feature} to {value}: {msg}")]
    Set {
        role: &'static str,
        id: String,
        feature: &'static str,
        value: String,
        msg: String,
    },
    #[error("{role} camera {id}: cannot read {feature}: {msg}")]
    Read {
        role: &'static str,
        id: String,
        feature: &'static str,
        msg: String,
    },
    #[error("{role} camera {id}: {what}: the camera reports {got}, expected {want}")]
    Mismatch {
        role: &'static str,
        id: String,
        what: &'static str,
        got: String,
        want: String,
    },
    #[error("{role} camera {id}: cannot start streaming: {msg}")]
    Stream {
        role: &'static str,
        id: String,
        msg: String,
    },
}

/// What a camera said about itself once configured.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    pub model: String,
    pub serial: String,
    pub address: String,
    pub pixel_format: String,
    pub width: u32,
    pub height: u32,
    pub payload: u64,
    /// PtpStatus where the camera has it ("Master", "Slave", "Disabled" ...).
    pub ptp_status: Option<String>,
    /// Helios2 only.
    pub tof: Option<TofInfo>,
}

/// The Helios2's coordinate scaling and factory calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct TofInfo {
    pub scale_mm: [f32; 3],
    pub offset_mm: [f32; 3],
    pub invalid_raw: u16,
    pub focal_length_px: Option<[f64; 2]>,
    pub optical_center_px: Option<[f64; 2]>,
    pub lens_distortion: Option<[f64; 5]>,
    pub operating_mode: Option<String>,
}

/// Bytes per pixel of the pixel formats oresight streams.
pub fn bytes_per_pixel(pixel_format: &str) -> Option<u64> {
    match pixel_format {
        "BayerRG8" => Some(1),
        "RGB8" => Some(3),
        "Coord3D_ABCY16" => Some(8),
        _ => None,
    }
}

/// An open, configured camera.
pub struct Device {
    pub camera: aravis::Camera,
    pub info: DeviceInfo,
    role: &'static str,
    id: String,
}

fn glib_msg(e: glib::Error) -> String {
    e.message().to_string()
}

/// The local address the kernel would send from to reach `ip`: the
/// interface a GigE Vision device at `ip` answers on. `connect` on a UDP
/// socket sends nothing.
fn interface_towards(ip: Ipv4Addr) -> std::io::Result<Ipv4Addr> {
    let s = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))?;
    s.connect((ip, 3956))?;
    match s.local_addr()?.ip() {
        std::net::IpAddr::V4(a) => Ok(a),
        std::net::IpAddr::V6(_) => Err(std::io::Error::other("no IPv4 route")),
    }
}

/// Opens the camera at an IPv4 address directly: no discovery broadcast.
fn open_by_ip(ip: Ipv4Addr) -> Result<aravis::Camera, String> {
    use glib::translate::{from_glib_full, ToGlibPtr};
    let local = interface_towards(ip).map_err(|e| format!("no route to {ip}: {e}"))?;
    let local = gio::InetAddress::from_string(&local.to_string()).ok_or("bad local address")?;
    let remote = gio::InetAddress::from_string(&ip.to_string()).ok_or("bad address")?;
    let mut err = std::ptr::null_mut();
    let device = unsafe {
        aravis_sys::arv_gv_device_new(local.to_glib_none().0, remote.to_glib_none().0, &mut err)
    };
    if !err.is_null() {
        let e: glib::Error = unsafe { from_glib_full(err) };
        return Err(glib_msg(e));
    }
    if device.is_null() {
        return Err("no GigE Vision device answers there".into());
    }
    let device: aravis::Device = unsafe { from_glib_full(device) };
    aravis::Camera::with_device(&device).map_err(glib_msg)
}

/// Opens the camera an id names: an IPv4 address, else a serial number or
/// an Aravis device id (found by discovery).
pub fn open(role: CameraRole, id: &str) -> Result<aravis::Camera, DeviceError> {
    let not_found = |msg: String| DeviceError::NotFound {
        role: role.name(),
        id: id.to_string(),
        msg,
    };
    if let Ok(ip) = id.parse::<Ipv4Addr>() {
        return open_by_ip(ip).map_err(not_found);
    }
    if let Ok(c) = aravis::Camera::new(Some(id)) {
        return Ok(c);
    }
    // A bare serial number: find the device whose serial it is.
    let list = unsafe { aravis::get_device_list() };
    let hit = list.iter().find(|d| {
        let dev_id = d.id.to_string_lossy();
        dev_id.ends_with(&format!("-{id}")) || dev_id == id
    });
    match hit {
        Some(d) => aravis::Camera::new(Some(&d.id.to_string_lossy())).map_err(|e| not_found(glib_msg(e))),
        None => Err(not_found(format!(
            "no device with that address, serial or id among the {} found; `oresight cameras` lists them",
            list.len()
        ))),
    }
}

impl Device {
    fn set_err(
        &self,
        feature: &'static str,
        value: impl std::fmt::Display,
        e: glib::Error,
    ) -> DeviceError {
        DeviceError::Set {
            role: self.role,
            id: self.id.clone(),
            feature,
            value: value.to_string(),
            msg: glib_msg(e),
        }
    }

    fn read_err(&self, feature: &'static str, e: glib::Error) -> DeviceError {
        DeviceError::Read {
            role: self.role,
            id: self.id.clone(),
            feature,
            msg: glib_msg(e),
        }
    }

    fn mismatch(
        &self,
        what: &'static str,
        got: impl Into<String>,
        want: impl Into<String>,
    ) -> DeviceError {
        DeviceError::Mismatch {
            role: self.role,
            id: self.id.clone(),
            what,
            got: got.into(),
            want: want.into(),
        }
    }

    fn has(&self, feature: &str) -> bool {
        self.camera.is_feature_available(feature).unwrap_or(false)
    }

    /// Opens the camera, writes every setting and checks what it reports.
    pub fn open_configured(s: &CameraSettings, ptp: bool) -> Result<Device, DeviceError> {
        // Aravis builds a camera's GenICam tree with GObject types it
        // registers on first use, and two threads doing that at once corrupt
        // them (seen: a SIGFPE opening both cameras together). One camera
        // is opened at a time; streaming is concurrent.
        static OPENING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _one_at_a_time = OPENING.lock().unwrap_or_else(|p| p.into_inner());
        let camera = open(s.role, &s.camera)?;
        let mut dev = Device {
            camera,
            info: DeviceInfo {
                model: String::new(),
                serial: String::new(),
                address: String::new(),
                pixel_format: String::new(),
                width: 0,
                height: 0,
                payload: 0,
                ptp_status: None,
                tof: None,
            },
            role: s.role.name(),
            id: s.camera.clone(),
        };
        dev.check_model(s)?;
        dev.configure(s, ptp)?;
        dev.info = dev.read_info(s)?;
        Ok(dev)
    }

    fn check_model(&self, s: &CameraSettings) -> Result<(), DeviceError> {
        let model = self
            .camera
            .model_name()
            .map_err(|e| self.read_err("DeviceModelName", e))?;
        if !model.starts_with(&s.model_prefix) {
            return Err(self.mismatch(
                "DeviceModelName",
                model.to_string(),
                format!(
                    "a model starting with {:?} ({}.model_prefix)",
                    s.model_prefix,
                    s.role.key()
                ),
            ));
        }
        Ok(())
    }

    /// Writes the whole configuration: on first start and after every
    /// reconnection (a rebooted camera has forgotten it).
    fn configure(&self, s: &CameraSettings, ptp: bool) -> Result<(), DeviceError> {
        let c = &self.camera;
        // A camera left streaming by a crashed daemon refuses region changes.
        let _ = c.stop_acquisition();
        c.set_pixel_format_from_string(&s.pixel_format)
            .map_err(|e| self.set_err("PixelFormat", &s.pixel_format, e))?;
        c.set_region(
            s.offset_x as i32,
            s.offset_y as i32,
            s.width as i32,
            s.height as i32,
        )
        .map_err(|e| {
            self.set_err(
                "Width/Height/OffsetX/OffsetY",
                format!("{}x{}+{}+{}", s.width, s.height, s.offset_x, s.offset_y),
                e,
            )
        })?;
        if self.has("AcquisitionFrameRateEnable") {
            c.set_boolean("AcquisitionFrameRateEnable", true)
                .map_err(|e| self.set_err("AcquisitionFrameRateEnable", true, e))?;
        }
        c.set_float("AcquisitionFrameRate", s.frame_rate_hz)
            .map_err(|e| self.set_err("AcquisitionFrameRate", s.frame_rate_hz, e))?;
        if let Some(us) = s.exposure_us {
            c.set_float("ExposureTime", us)
                .map_err(|e| self.set_err("ExposureTime", us, e))?;
        }
        if let Some(db) = s.gain_db {
            c.set_float("Gain", db)
                .map_err(|e| self.set_err("Gain", db, e))?;
        }
        if let Some(mode) = &s.operating_mode {
            c.set_string("Scan3dOperatingMode", mode)
                .map_err(|e| self.set_err("Scan3dOperatingMode", mode, e))?;
        }
        c.gv_set_packet_size(s.packet_size as i32)
            .map_err(|e| self.set_err("GevSCPSPacketSize", s.packet_size, e))?;
        if self.has("GevSCPD") {
            // GevSCPD counts timestamp ticks; LUCID cameras tick in ns.
            c.set_integer("GevSCPD", s.packet_delay_ns as i64)
                .map_err(|e| self.set_err("GevSCPD", s.packet_delay_ns, e))?;
        }
        if self.has("PtpEnable") {
            c.set_boolean("PtpEnable", ptp)
                .map_err(|e| self.set_err("PtpEnable", ptp, e))?;
        } else if ptp {
            tracing::warn!(
                "{} camera {}: has no PtpEnable; frames are paired by arrival time",
                self.role,
                self.id
            );
        }
        c.set_acquisition_mode(aravis::AcquisitionMode::Continuous)
            .map_err(|e| self.set_err("AcquisitionMode", "Continuous", e))?;
        Ok(())
    }

    fn read_info(&self, s: &CameraSettings) -> Result<DeviceInfo, DeviceError> {
        let c = &self.camera;
        let model = c
            .model_name()
            .map_err(|e| self.read_err("DeviceModelName", e))?
            .to_string();
        let serial = c
            .device_serial_number()
            .map(|s| s.to_string())
            .unwrap_or_default();
        let pixel_format = c
            .pixel_format_as_string()
            .map_err(|e| self.read_err("PixelFormat", e))?
            .to_string();
        if pixel_format != s.pixel_format {
            return Err(self.mismatch("PixelFormat", pixel_format, s.pixel_format.clone()));
        }
        let (_, _, w, h) = c.region().map_err(|e| self.read_err("Width/Height", e))?;
        if (w as u32, h as u32) != (s.width, s.height) {
            return Err(self.mismatch(
                "region",
                format!("{w}x{h}"),
                format!("{}x{}", s.width, s.height),
            ));
        }
        let payload = c.payload().map_err(|e| self.read_err("PayloadSize", e))? as u64;
        let want = s.width as u64 * s.height as u64 * bytes_per_pixel(&s.pixel_format).unwrap_or(0);
        if payload != want {
            return Err(self.mismatch(
                "PayloadSize",
                format!("{payload} bytes"),
                format!("{want} bytes ({}x{} {})", s.width, s.height, s.pixel_format),
            ));
        }
        let address = c
            .device()
            .and_then(|d| d.downcast::<aravis::GvDevice>().ok())
            .and_then(|g| g.device_address())
            .and_then(|a| a.downcast::<gio::InetSocketAddress>().ok())
            .map(|a| a.address().to_string())
            .unwrap_or_default();
        let ptp_status = self
            .has("PtpStatus")
            .then(|| c.string("PtpStatus").ok())
            .flatten()
            .map(|s| s.to_string());
        let tof = (s.role == CameraRole::Tof)
            .then(|| self.read_tof())
            .transpose()?;
        Ok(DeviceInfo {
            model,
            serial,
            address,
            pixel_format,
            width: w as u32,
            height: h as u32,
            payload,
            ptp_status,
            tof,
        })
    }

    /// Scan3dCoordinateScale / Offset for A, B and C, the invalid marker,
    /// and the factory intrinsics and distortion where the camera has them.
    fn read_tof(&self) -> Result<TofInfo, DeviceError> {
        let c = &self.camera;
        let (mut scale, mut offset) = ([0f32; 3], [0f32; 3]);
        for (i, sel) in ["CoordinateA", "CoordinateB", "CoordinateC"]
            .iter()
            .enumerate()
        {
            c.set_string("Scan3dCoordinateSelector", sel)
                .map_err(|e| self.set_err("Scan3dCoordinateSelector", sel, e))?;
            scale[i] =
                c.float("Scan3dCoordinateScale")
                    .map_err(|e| self.read_err("Scan3dCoordinateScale", e))? as f32;
            offset[i] = c
                .float("Scan3dCoordinateOffset")
                .map_err(|e| self.read_err("Scan3dCoordinateOffset", e))?
                as f32;
        }
        if scale.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(self.mismatch(
                "Scan3dCoordinateScale",
                format!("{scale:?}"),
                "positive scales",
            ));
        }
        let invalid_raw = if self.has("Scan3dInvalidDataValue") {
            c.float("Scan3dInvalidDataValue")
                .map(|v| v.clamp(0.0, 65535.0) as u16)
                .unwrap_or(65535)
        } else {
            65535
        };
        let float = |f: &str| self.has(f).then(|| c.float(f).ok()).flatten();
        let pair = |a: &str, b: &str| float(a).zip(float(b)).map(|(x, y)| [x, y]);
        // A camera without a factory calibration reports zeros.
        let focal_length_px =
            pair("CalibFocalLengthX", "CalibFocalLengthY").filter(|f| f[0] > 0.0 && f[1] > 0.0);
        let lens_distortion = (focal_length_px.is_some()
            && self.has("CalibLensDistortionValueSelector"))
        .then(|| {
            let mut d = [0.0; 5];
            for (i, v) in d.iter_mut().enumerate() {
                c.set_string("CalibLensDistortionValueSelector", &format!("Value{i}"))
                    .ok()?;
                *v = c.float("CalibLensDistortionValue").ok()?;
            }
            Some(d)
        })
        .flatten();
        Ok(TofInfo {
            scale_mm: scale,
            offset_mm: offset,
            invalid_raw,
            optical_center_px: focal_length_px
                .and(pair("CalibOpticalCenterX", "CalibOpticalCenterY")),
            focal_length_px,
            lens_distortion,
            operating_mode: self
                .has("Scan3dOperatingMode")
                .then(|| c.string("Scan3dOperatingMode").ok())
                .flatten()
                .map(|s| s.to_string()),
        })
    }

    /// A stream with `buffers` buffers of the payload size queued, and
    /// acquisition started.
    pub fn start_stream(&self, s: &CameraSettings) -> Result<aravis::Stream, DeviceError> {
        let err = |msg: String| DeviceError::Stream {
            role: self.role,
            id: self.id.clone(),
            msg,
        };
        let stream = self.camera.create_stream().map_err(|e| err(glib_msg(e)))?;
        if let Ok(gv) = stream.clone().downcast::<aravis::GvStream>() {
            gv.set_socket_buffer(aravis::GvStreamSocketBuffer::Fixed);
            gv.set_socket_buffer_size(s.socket_buffer_bytes as i32);
        }
        for _ in 0..s.buffers {
            stream.push_buffer(aravis::Buffer::new_allocate(self.info.payload as usize));
        }
        self.camera
            .start_acquisition()
            .map_err(|e| err(glib_msg(e)))?;
        Ok(stream)
    }
}

/// One GenICam device found by discovery.
#[derive(Clone, Debug, PartialEq)]
pub struct Listed {
    pub id: String,
    pub model: String,
    pub serial: String,
    pub address: String,
    pub protocol: String,
}

/// Every GenICam device Aravis finds (GigE Vision discovery broadcasts on
/// every interface; USB3 Vision enumerates the bus).
pub fn list() -> Vec<Listed> {
    use std::ffi::CStr;
    let text = |p: *const std::os::raw::c_char| {
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    unsafe {
        aravis_sys::arv_update_device_list();
        (0..aravis_sys::arv_get_n_devices())
            .map(|i| Listed {
                id: text(aravis_sys::arv_get_device_id(i)),
                model: text(aravis_sys::arv_get_device_model(i)),
                serial: text(aravis_sys::arv_get_device_serial_nbr(i)),
                address: text(aravis_sys::arv_get_device_address(i)),
                protocol: text(aravis_sys::arv_get_device_protocol(i)),
            })
            .collect()
    }
}

/// The features a site engineer checks first, as (name, value) pairs;
/// a feature the camera lacks is left out.
pub fn describe(camera: &aravis::Camera) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let has = |f: &str| camera.is_feature_available(f).unwrap_or(false);
    let read = |f: &str, out: &mut Vec<(String, String)>| {
        if !has(f) {
            return;
        }
        // Aravis converts between feature kinds; strings read best for
        // enumerations and names, numbers for the rest.
        let v = camera
            .string(f)
            .map(|s| s.to_string())
            .or_else(|_| camera.float(f).map(|v| format!("{v}")))
            .or_else(|_| camera.integer(f).map(|v| v.to_string()))
            .or_else(|_| camera.boolean(f).map(|v| v.to_string()));
        if let Ok(v) = v {
            out.push((f.to_string(), v));
        }
    };
    for f in [
        "DeviceVendorName",
        "DeviceModelName",
        "DeviceSerialNumber",
        "DeviceVersion",
        "SensorWidth",
        "SensorHeight",
        "Width",
        "Height",
        "OffsetX",
        "OffsetY",
        "PixelFormat",
        "PayloadSize",
        "AcquisitionFrameRate",
        "ExposureTime",
        "Gain",
        "GevSCPSPacketSize",
        "GevSCPD",
        "PtpEnable",
        "PtpStatus",
        "Scan3dOperatingMode",
        "Scan3dInvalidDataValue",
        "CalibFocalLengthX",
        "CalibFocalLengthY",
        "CalibOpticalCenterX",
        "CalibOpticalCenterY",
    ] {
        read(f, &mut out);
    }
    if let Ok(formats) = camera.dup_available_pixel_formats_as_strings() {
        out.push((
            "PixelFormat (available)".into(),
            formats
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
    if has("Scan3dCoordinateSelector") {
        for sel in ["CoordinateA", "CoordinateB", "CoordinateC"] {
            if camera.set_string("Scan3dCoordinateSelector", sel).is_ok() {
                for f in ["Scan3dCoordinateScale", "Scan3dCoordinateOffset"] {
                    if let Ok(v) = camera.float(f) {
                        out.push((format!("{f}[{sel}]"), format!("{v}")));
                    }
                }
            }
        }
    }
    if has("CalibLensDistortionValueSelector") {
        for i in 0..5 {
            if camera
                .set_string("CalibLensDistortionValueSelector", &format!("Value{i}"))
                .is_ok()
            {
                if let Ok(v) = camera.float("CalibLensDistortionValue") {
                    out.push((
                        format!("CalibLensDistortionValue[Value{i}]"),
                        format!("{v}"),
                    ));
                }
            }
        }
    }
    out
}
