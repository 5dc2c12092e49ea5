//! `[source.rgb]`, `[source.tof]` and the pairing and recovery keys of
//! `[source]`: how the daemon finds, sets up and watches the two GigE Vision
//! cameras. Values left out take the camera role's default (the Triton's or
//! the Helios2's); `CameraConfig::resolve` fills them in at the edge.

use serde::{Deserialize, Serialize};

/// Which camera a setting or a message is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CameraRole {
    Rgb,
    Tof,
}

impl CameraRole {
    pub fn name(self) -> &'static str {
        match self {
            CameraRole::Rgb => "rgb",
            CameraRole::Tof => "tof",
        }
    }

    /// The config table of this camera, for messages.
    pub fn key(self) -> &'static str {
        match self {
            CameraRole::Rgb => "source.rgb",
            CameraRole::Tof => "source.tof",
        }
    }
}

/// One camera as the config file states it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Serial number, Aravis device id, or IPv4 address (opened directly,
    /// without discovery). Empty: not configured.
    pub camera: String,
    /// DeviceModelName must start with this [Triton: "TRI", Helios2: "HT"].
    pub model_prefix: Option<String>,
    /// PixelFormat [Triton: "BayerRG8" (demosaiced on the host) or "RGB8";
    /// Helios2: "Coord3D_ABCY16", the only one the analysis decodes].
    pub pixel_format: Option<String>,
    /// Region [Triton: 2048x1536, Helios2: 640x480, offsets 0].
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub offset_x: u32,
    pub offset_y: u32,
    /// ExposureTime in microseconds; unset leaves the camera's own.
    pub exposure_us: Option<f64>,
    /// Gain in dB; unset leaves the camera's own.
    pub gain_db: Option<f64>,
    /// AcquisitionFrameRate [Triton 35, Helios2 30].
    pub frame_rate_hz: Option<f64>,
    /// GevSCPSPacketSize in bytes, set explicitly (automatic negotiation
    /// is unreliable and does not work on loopback) [1400: any network; use
    /// 8192 or more with jumbo frames, docs/cameras.md].
    pub packet_size: Option<u32>,
    /// Inter-packet delay (GevSCPD), nanoseconds (default 0).
    pub packet_delay_ns: u64,
    /// Receive socket buffer of the stream, bytes [16 MiB].
    pub socket_buffer_bytes: Option<u32>,
    /// Stream buffers queued for Aravis (default 8).
    pub buffers: Option<u32>,
    /// Helios2 only: Scan3dOperatingMode, e.g. "Distance6000mmSingleFreq";
    /// unset leaves the camera's own.
    pub operating_mode: Option<String>,
}

/// A camera's settings with every default filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraSettings {
    pub role: CameraRole,
    pub camera: String,
    pub model_prefix: String,
    pub pixel_format: String,
    pub width: u32,
    pub height: u32,
    pub offset_x: u32,
    pub offset_y: u32,
    pub exposure_us: Option<f64>,
    pub gain_db: Option<f64>,
    pub frame_rate_hz: f64,
    pub packet_size: u32,
    pub packet_delay_ns: u64,
    pub socket_buffer_bytes: u32,
    pub buffers: u32,
    pub operating_mode: Option<String>,
}

impl CameraConfig {
    pub fn resolve(&self, role: CameraRole) -> CameraSettings {
        let (prefix, format, (w, h), fps) = match role {
            CameraRole::Rgb => ("TRI", "BayerRG8", (2048, 1536), 35.0),
            CameraRole::Tof => ("HT", "Coord3D_ABCY16", (640, 480), 30.0),
        };
        CameraSettings {
            role,
            camera: self.camera.clone(),
            model_prefix: self.model_prefix.clone().unwrap_or_else(|| prefix.into()),
            pixel_format: self.pixel_format.clone().unwrap_or_else(|| format.into()),
            width: self.width.unwrap_or(w),
            height: self.height.unwrap_or(h),
            offset_x: self.offset_x,
            offset_y: self.offset_y,
            exposure_us: self.exposure_us,
            gain_db: self.gain_db,
            frame_rate_hz: self.frame_rate_hz.unwrap_or(fps),
            packet_size: self.packet_size.unwrap_or(1400),
            packet_delay_ns: self.packet_delay_ns,
            socket_buffer_bytes: self.socket_buffer_bytes.unwrap_or(16 << 20),
            buffers: self.buffers.unwrap_or(8),
            operating_mode: self.operating_mode.clone(),
        }
    }
}

/// Which clock pairs the frames.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TimestampMode {
    /// The cameras' timestamps when both report a PTP lock, else host
    /// arrival time (with a warning).
    #[default]
    Auto,
    /// Always the cameras' timestamps (their clocks must be related: PTP).
    Camera,
    /// Always the host's arrival time.
    Host,
}

/// Pairing and recovery, for `kind = "cameras"`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// An RGB frame pairs with the ToF frame nearest in time within this.
    pub pair_tolerance_ms: f64,
    pub timestamps: TimestampMode,
    /// Set PtpEnable on both cameras (a grandmaster must be on the network).
    pub ptp: bool,
    /// A camera that delivers no frame for this long is lost.
    pub lost_after_ms: u64,
    /// Retries of a lost or absent camera start after this and double up to
    /// `retry_max_ms`.
    pub retry_min_ms: u64,
    pub retry_max_ms: u64,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            pair_tolerance_ms: 20.0,
            timestamps: TimestampMode::Auto,
            ptp: false,
            lost_after_ms: 2000,
            retry_min_ms: 250,
            retry_max_ms: 10_000,
        }
    }
}
