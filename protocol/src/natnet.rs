//! NatNet (OptiTrack Motive's streaming protocol): the frame-of-data, server-info and
//! connect packets, for NatNet 3.0 to 4.1.
//!
//! Every packet starts with a `u16` message id and a `u16` payload size, then the payload,
//! all little endian. A frame of data (`id 7`) is: frame number; marker sets (name, points);
//! legacy unlabeled points; rigid bodies (id, position, quaternion, mean error, params);
//! skeletons (id, bones as rigid bodies); assets (NatNet ≥ 4.1: id, rigid bodies, markers);
//! labeled markers (id, position, size, params, residual); force plates and devices (id,
//! channels of samples); then timecode and subframe, timestamp (s, f64), the three
//! high-resolution host-tick stamps (camera mid-exposure, data received, transmit), the PTP
//! precision timestamp (NatNet ≥ 4.1: seconds, fraction), frame params, and an end tag.
//! From NatNet 4.1 every section's count is followed by its size in bytes.
//! Positions are in metres, as Motive streams by default.
//!
//! The decoder checks every length against the bytes present and never trusts a count
//! beyond them: a malformed or truncated packet is an error naming the section, never a
//! panic or an oversized allocation.

/// `NAT_CONNECT`: a client asks the server for its info.
pub const NAT_CONNECT: u16 = 0;
/// `NAT_SERVERINFO`: the server's name, versions and clock.
pub const NAT_SERVERINFO: u16 = 1;
/// `NAT_FRAMEOFDATA`: one frame of mocap data.
pub const NAT_FRAMEOFDATA: u16 = 7;
/// `NAT_KEEPALIVE`: a unicast client telling the server where to send frames.
pub const NAT_KEEPALIVE: u16 = 10;
/// Marker params bit: the marker is not part of a labeled model.
pub const MARKER_UNLABELED: i16 = 0x10;
/// Ticks per second of the host-tick stamps when no SERVERINFO said otherwise (Motive
/// reports Windows' performance-counter frequency, usually 10 MHz).
pub const DEFAULT_CLOCK_FREQUENCY_HZ: u64 = 10_000_000;
/// Length of the fixed name field in sender info.
pub const NAME_LEN: usize = 256;

/// A NatNet protocol version (the server's, from SERVERINFO, decides the frame layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct NatNetVersion {
    /// Major.
    pub major: u8,
    /// Minor.
    pub minor: u8,
}

impl NatNetVersion {
    /// NatNet 3.0.
    pub const V3_0: NatNetVersion = NatNetVersion { major: 3, minor: 0 };
    /// NatNet 4.1, Motive 3.1's.
    pub const V4_1: NatNetVersion = NatNetVersion { major: 4, minor: 1 };

    fn at_least_4_1(self) -> bool {
        self >= Self::V4_1
    }
}

/// A rigid body (or a skeleton bone, or an asset's rigid body).
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBody {
    /// Its id.
    pub id: i32,
    /// Position, m.
    pub position: [f32; 3],
    /// Orientation quaternion `[qx, qy, qz, qw]`.
    pub orientation: [f32; 4],
    /// Mean marker error, m.
    pub mean_error: f32,
    /// Flags: bit 0 tracking valid.
    pub params: i16,
}

/// A labeled marker (or an asset's marker).
#[derive(Clone, Debug, PartialEq)]
pub struct LabeledMarker {
    /// Id: for passive markers of a legacy asset, asset id in the high word and member id
    /// in the low word; otherwise the point-cloud (track) id.
    pub id: i32,
    /// Position, m.
    pub position: [f32; 3],
    /// Marker size, m.
    pub size: f32,
    /// Flags: 0x01 occluded, 0x02 point-cloud solved, 0x04 model solved, 0x08 has model,
    /// 0x10 unlabeled, 0x20 active.
    pub params: i16,
    /// Reconstruction residual, m.
    pub residual: f32,
}

/// A named marker set with its points.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerSet {
    /// Its name.
    pub name: String,
    /// Its points, m.
    pub markers: Vec<[f32; 3]>,
}

/// A skeleton: bones as rigid bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    /// Its id.
    pub id: i32,
    /// Its bones.
    pub bones: Vec<RigidBody>,
}

/// An asset (NatNet ≥ 4.1).
#[derive(Clone, Debug, PartialEq)]
pub struct Asset {
    /// Its id.
    pub id: i32,
    /// Its rigid bodies.
    pub rigid_bodies: Vec<RigidBody>,
    /// Its markers.
    pub markers: Vec<LabeledMarker>,
}

/// A force plate or analog device: channels of samples.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalogDevice {
    /// Its id.
    pub id: i32,
    /// Per channel, the samples of this frame.
    pub channels: Vec<Vec<f32>>,
}

/// One frame of mocap data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameOfData {
    /// Motive's frame number.
    pub frame_number: i32,
    /// Marker sets.
    pub marker_sets: Vec<MarkerSet>,
    /// Legacy unlabeled points.
    pub unlabeled: Vec<[f32; 3]>,
    /// Rigid bodies.
    pub rigid_bodies: Vec<RigidBody>,
    /// Skeletons.
    pub skeletons: Vec<Skeleton>,
    /// Assets (sent only from NatNet 4.1).
    pub assets: Vec<Asset>,
    /// Labeled markers (every reconstructed marker with an id).
    pub labeled_markers: Vec<LabeledMarker>,
    /// Force plates.
    pub force_plates: Vec<AnalogDevice>,
    /// Other analog devices.
    pub devices: Vec<AnalogDevice>,
    /// SMPTE timecode.
    pub timecode: u32,
    /// Timecode subframe.
    pub timecode_subframe: u32,
    /// Motive's frame timestamp, s.
    pub timestamp_s: f64,
    /// Host high-resolution ticks at the cameras' mid-exposure.
    pub mid_exposure_ticks: u64,
    /// Host ticks when the camera data was received.
    pub data_received_ticks: u64,
    /// Host ticks when the frame was transmitted.
    pub transmit_ticks: u64,
    /// PTP precision timestamp, seconds (NatNet ≥ 4.1).
    pub precision_secs: u32,
    /// PTP precision timestamp, fractional seconds (NatNet ≥ 4.1).
    pub precision_fraction: u32,
    /// Frame flags: 0x01 recording, 0x02 tracked models changed.
    pub params: i16,
}

/// The server's answer to NAT_CONNECT.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerInfo {
    /// The application's name (e.g. `Motive`).
    pub name: String,
    /// The application's version.
    pub app_version: [u8; 4],
    /// The NatNet version it streams.
    pub natnet_version: [u8; 4],
    /// Ticks per second of the host high-resolution clock.
    pub clock_frequency: u64,
    /// The data port frames are sent from.
    pub data_port: u16,
    /// Whether frames are multicast.
    pub multicast: bool,
    /// The multicast group.
    pub multicast_group: [u8; 4],
}

impl ServerInfo {
    /// The NatNet version as a layout selector.
    pub fn version(&self) -> NatNetVersion {
        NatNetVersion { major: self.natnet_version[0], minor: self.natnet_version[1] }
    }
}

/// A decoded packet.
#[derive(Clone, Debug, PartialEq)]
pub enum Packet {
    /// A client's connect request (its payload is not interpreted).
    Connect,
    /// Server info.
    ServerInfo(ServerInfo),
    /// A frame of data.
    Frame(Box<FrameOfData>),
    /// Another message id, not interpreted.
    Other(u16),
}

/// Why a packet could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NatNetError {
    /// Shorter than its header or than the size it announces.
    #[error("packet of {got} bytes announces {announced} payload bytes")]
    Length {
        /// Bytes received.
        got: usize,
        /// Payload bytes announced plus the 4-byte header.
        announced: usize,
    },
    /// A section ran past the end of the payload.
    #[error("truncated in {section} at byte {at}")]
    Truncated {
        /// Which section.
        section: &'static str,
        /// Offset in the payload.
        at: usize,
    },
    /// A count that is negative or cannot fit the remaining bytes.
    #[error("{section}: count {count} does not fit the packet")]
    Count {
        /// Which section.
        section: &'static str,
        /// The count read.
        count: i64,
    },
    /// A 4.1 section size that disagrees with its content.
    #[error("{section}: section size {announced} but its content is {actual} bytes")]
    SectionSize {
        /// Which section.
        section: &'static str,
        /// Size announced.
        announced: i64,
        /// Size of what was decoded.
        actual: usize,
    },
}

struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn vec3(&mut self, v: &[f32; 3]) {
        v.iter().for_each(|x| self.f32(*x));
    }
    fn count(&mut self, n: usize) {
        self.i32(i32::try_from(n).unwrap_or(i32::MAX));
    }
    /// A section: its count, (4.1+) its byte size, then its content.
    fn section(&mut self, n: usize, sized: bool, content: impl FnOnce(&mut Writer)) {
        self.count(n);
        let mut inner = Writer { buf: Vec::new() };
        content(&mut inner);
        if sized {
            self.count(inner.buf.len());
        }
        self.buf.extend_from_slice(&inner.buf);
    }
    fn rigid_body(&mut self, rb: &RigidBody) {
        self.i32(rb.id);
        self.vec3(&rb.position);
        rb.orientation.iter().for_each(|q| self.f32(*q));
        self.f32(rb.mean_error);
        self.i16(rb.params);
    }
    fn marker(&mut self, m: &LabeledMarker) {
        self.i32(m.id);
        self.vec3(&m.position);
        self.f32(m.size);
        self.i16(m.params);
        self.f32(m.residual);
    }
    fn analog(&mut self, d: &AnalogDevice) {
        self.i32(d.id);
        self.count(d.channels.len());
        for ch in &d.channels {
            self.count(ch.len());
            ch.iter().for_each(|x| self.f32(*x));
        }
    }
}

fn with_header(id: u16, payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 4);
    out.extend_from_slice(&id.to_le_bytes());
    out.extend_from_slice(&u16::try_from(payload.len()).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Encodes a frame of data as NatNet `version` lays it out (header included).
pub fn encode_frame(f: &FrameOfData, version: NatNetVersion) -> Vec<u8> {
    let sized = version.at_least_4_1();
    let mut w = Writer { buf: Vec::new() };
    w.i32(f.frame_number);
    w.section(f.marker_sets.len(), sized, |w| {
        for ms in &f.marker_sets {
            w.buf.extend_from_slice(ms.name.as_bytes());
            w.buf.push(0);
            w.count(ms.markers.len());
            ms.markers.iter().for_each(|m| w.vec3(m));
        }
    });
    w.section(f.unlabeled.len(), sized, |w| f.unlabeled.iter().for_each(|m| w.vec3(m)));
    w.section(f.rigid_bodies.len(), sized, |w| f.rigid_bodies.iter().for_each(|rb| w.rigid_body(rb)));
    w.section(f.skeletons.len(), sized, |w| {
        for s in &f.skeletons {
            w.i32(s.id);
            w.count(s.bones.len());
            s.bones.iter().for_each(|b| w.rigid_body(b));
        }
    });
    if sized {
        w.section(f.assets.len(), true, |w| {
            for a in &f.assets {
                w.i32(a.id);
                w.count(a.rigid_bodies.len());
                a.rigid_bodies.iter().for_each(|rb| w.rigid_body(rb));
                w.count(a.markers.len());
                a.markers.iter().for_each(|m| w.marker(m));
            }
        });
    }
    w.section(f.labeled_markers.len(), sized, |w| f.labeled_markers.iter().for_each(|m| w.marker(m)));
    w.section(f.force_plates.len(), sized, |w| f.force_plates.iter().for_each(|d| w.analog(d)));
    w.section(f.devices.len(), sized, |w| f.devices.iter().for_each(|d| w.analog(d)));
    w.u32(f.timecode);
    w.u32(f.timecode_subframe);
    w.buf.extend_from_slice(&f.timestamp_s.to_le_bytes());
    w.u64(f.mid_exposure_ticks);
    w.u64(f.data_received_ticks);
    w.u64(f.transmit_ticks);
    if sized {
        w.u32(f.precision_secs);
        w.u32(f.precision_fraction);
    }
    w.i16(f.params);
    w.i32(0); // end-of-data tag
    with_header(NAT_FRAMEOFDATA, w.buf)
}

fn sender_bytes(w: &mut Writer, name: &str, app: [u8; 4], natnet: [u8; 4]) {
    let mut field = [0u8; NAME_LEN];
    let n = name.len().min(NAME_LEN - 1);
    field[..n].copy_from_slice(&name.as_bytes()[..n]);
    w.buf.extend_from_slice(&field);
    w.buf.extend_from_slice(&app);
    w.buf.extend_from_slice(&natnet);
}

/// Encodes a SERVERINFO packet.
pub fn encode_server_info(s: &ServerInfo) -> Vec<u8> {
    let mut w = Writer { buf: Vec::new() };
    sender_bytes(&mut w, &s.name, s.app_version, s.natnet_version);
    w.u64(s.clock_frequency);
    w.buf.extend_from_slice(&s.data_port.to_le_bytes());
    w.buf.push(u8::from(s.multicast));
    w.buf.extend_from_slice(&s.multicast_group);
    with_header(NAT_SERVERINFO, w.buf)
}

/// Encodes a NAT_KEEPALIVE message (no payload).
pub fn encode_keepalive() -> Vec<u8> {
    with_header(NAT_KEEPALIVE, Vec::new())
}

/// Encodes a NAT_CONNECT request from a client called `name` speaking `natnet`.
pub fn encode_connect(name: &str, natnet: [u8; 4]) -> Vec<u8> {
    let mut w = Writer { buf: Vec::new() };
    sender_bytes(&mut w, name, [0, 1, 0, 0], natnet);
    with_header(NAT_CONNECT, w.buf)
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, section: &'static str) -> Result<&'a [u8], NatNetError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else { return Err(NatNetError::Truncated { section, at: self.pos }) };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self, section: &'static str) -> Result<[u8; N], NatNetError> {
        let s = self.take(N, section)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn i32(&mut self, s: &'static str) -> Result<i32, NatNetError> {
        Ok(i32::from_le_bytes(self.arr(s)?))
    }
    fn u32(&mut self, s: &'static str) -> Result<u32, NatNetError> {
        Ok(u32::from_le_bytes(self.arr(s)?))
    }
    fn u64(&mut self, s: &'static str) -> Result<u64, NatNetError> {
        Ok(u64::from_le_bytes(self.arr(s)?))
    }
    fn f32(&mut self, s: &'static str) -> Result<f32, NatNetError> {
        Ok(f32::from_le_bytes(self.arr(s)?))
    }
    fn i16(&mut self, s: &'static str) -> Result<i16, NatNetError> {
        Ok(i16::from_le_bytes(self.arr(s)?))
    }
    fn vec3(&mut self, s: &'static str) -> Result<[f32; 3], NatNetError> {
        Ok([self.f32(s)?, self.f32(s)?, self.f32(s)?])
    }
    /// A count whose elements take at least `min_size` bytes each.
    fn count(&mut self, min_size: usize, section: &'static str) -> Result<usize, NatNetError> {
        let n = self.i32(section)?;
        let remaining = self.buf.len() - self.pos;
        match usize::try_from(n) {
            Ok(n) if n.saturating_mul(min_size.max(1)) <= remaining => Ok(n),
            _ => Err(NatNetError::Count { section, count: i64::from(n) }),
        }
    }
    fn cstring(&mut self, section: &'static str) -> Result<String, NatNetError> {
        let rest = &self.buf[self.pos..];
        let len = rest.iter().position(|&b| b == 0).ok_or(NatNetError::Truncated { section, at: self.pos })?;
        let s = String::from_utf8_lossy(&rest[..len]).into_owned();
        self.pos += len + 1;
        Ok(s)
    }
    fn rigid_body(&mut self, s: &'static str) -> Result<RigidBody, NatNetError> {
        Ok(RigidBody {
            id: self.i32(s)?,
            position: self.vec3(s)?,
            orientation: [self.f32(s)?, self.f32(s)?, self.f32(s)?, self.f32(s)?],
            mean_error: self.f32(s)?,
            params: self.i16(s)?,
        })
    }
    fn marker(&mut self, s: &'static str) -> Result<LabeledMarker, NatNetError> {
        Ok(LabeledMarker {
            id: self.i32(s)?,
            position: self.vec3(s)?,
            size: self.f32(s)?,
            params: self.i16(s)?,
            residual: self.f32(s)?,
        })
    }
    fn analog(&mut self, s: &'static str) -> Result<AnalogDevice, NatNetError> {
        let id = self.i32(s)?;
        let n = self.count(4, s)?;
        let mut channels = Vec::with_capacity(n);
        for _ in 0..n {
            let k = self.count(4, s)?;
            channels.push((0..k).map(|_| self.f32(s)).collect::<Result<Vec<_>, _>>()?);
        }
        Ok(AnalogDevice { id, channels })
    }
    /// A section's count, its 4.1 size, and its items decoded by `item`.
    fn section<T>(
        &mut self,
        sized: bool,
        min_item: usize,
        section: &'static str,
        mut item: impl FnMut(&mut Self) -> Result<T, NatNetError>,
    ) -> Result<Vec<T>, NatNetError> {
        let n = self.count(min_item, section)?;
        let announced = if sized { Some(self.i32(section)?) } else { None };
        let start = self.pos;
        let items = (0..n).map(|_| item(self)).collect::<Result<Vec<T>, _>>()?;
        if let Some(a) = announced
            && i64::from(a) != (self.pos - start) as i64
        {
            return Err(NatNetError::SectionSize { section, announced: i64::from(a), actual: self.pos - start });
        }
        Ok(items)
    }
}

const RIGID_BODY_LEN: usize = 4 + 12 + 16 + 4 + 2;
const MARKER_LEN: usize = 4 + 12 + 4 + 2 + 4;

fn decode_frame(payload: &[u8], version: NatNetVersion) -> Result<FrameOfData, NatNetError> {
    let sized = version.at_least_4_1();
    let mut r = Reader { buf: payload, pos: 0 };
    let mut f = FrameOfData { frame_number: r.i32("frame number")?, ..FrameOfData::default() };
    f.marker_sets = r.section(sized, 5, "marker sets", |r| {
        let name = r.cstring("marker sets")?;
        let n = r.count(12, "marker sets")?;
        let markers = (0..n).map(|_| r.vec3("marker sets")).collect::<Result<Vec<_>, _>>()?;
        Ok(MarkerSet { name, markers })
    })?;
    f.unlabeled = r.section(sized, 12, "unlabeled markers", |r| r.vec3("unlabeled markers"))?;
    f.rigid_bodies = r.section(sized, RIGID_BODY_LEN, "rigid bodies", |r| r.rigid_body("rigid bodies"))?;
    f.skeletons = r.section(sized, 8, "skeletons", |r| {
        let id = r.i32("skeletons")?;
        let n = r.count(RIGID_BODY_LEN, "skeletons")?;
        let bones = (0..n).map(|_| r.rigid_body("skeletons")).collect::<Result<Vec<_>, _>>()?;
        Ok(Skeleton { id, bones })
    })?;
    if sized {
        f.assets = r.section(true, 12, "assets", |r| {
            let id = r.i32("assets")?;
            let n = r.count(RIGID_BODY_LEN, "assets")?;
            let rigid_bodies = (0..n).map(|_| r.rigid_body("assets")).collect::<Result<Vec<_>, _>>()?;
            let m = r.count(MARKER_LEN, "assets")?;
            let markers = (0..m).map(|_| r.marker("assets")).collect::<Result<Vec<_>, _>>()?;
            Ok(Asset { id, rigid_bodies, markers })
        })?;
    }
    f.labeled_markers = r.section(sized, MARKER_LEN, "labeled markers", |r| r.marker("labeled markers"))?;
    f.force_plates = r.section(sized, 8, "force plates", |r| r.analog("force plates"))?;
    f.devices = r.section(sized, 8, "devices", |r| r.analog("devices"))?;
    f.timecode = r.u32("suffix")?;
    f.timecode_subframe = r.u32("suffix")?;
    f.timestamp_s = f64::from_le_bytes(r.arr("suffix")?);
    f.mid_exposure_ticks = r.u64("suffix")?;
    f.data_received_ticks = r.u64("suffix")?;
    f.transmit_ticks = r.u64("suffix")?;
    if sized {
        f.precision_secs = r.u32("suffix")?;
        f.precision_fraction = r.u32("suffix")?;
    }
    f.params = r.i16("suffix")?;
    r.i32("end-of-data tag")?;
    Ok(f)
}

fn decode_server_info(payload: &[u8]) -> Result<ServerInfo, NatNetError> {
    let mut r = Reader { buf: payload, pos: 0 };
    let name_field = r.take(NAME_LEN, "server info")?;
    let end = name_field.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
    Ok(ServerInfo {
        name: String::from_utf8_lossy(&name_field[..end]).into_owned(),
        app_version: r.arr("server info")?,
        natnet_version: r.arr("server info")?,
        clock_frequency: r.u64("server info")?,
        data_port: u16::from_le_bytes(r.arr("server info")?),
        multicast: r.arr::<1>("server info")?[0] != 0,
        multicast_group: r.arr("server info")?,
    })
}

/// Decodes one datagram; frames are laid out as NatNet `version` (the server's).
pub fn decode_packet(datagram: &[u8], version: NatNetVersion) -> Result<Packet, NatNetError> {
    if datagram.len() < 4 {
        return Err(NatNetError::Length { got: datagram.len(), announced: 4 });
    }
    let id = u16::from_le_bytes([datagram[0], datagram[1]]);
    let n = usize::from(u16::from_le_bytes([datagram[2], datagram[3]]));
    if datagram.len() < 4 + n {
        return Err(NatNetError::Length { got: datagram.len(), announced: 4 + n });
    }
    let payload = &datagram[4..4 + n];
    Ok(match id {
        NAT_CONNECT => Packet::Connect,
        NAT_SERVERINFO => Packet::ServerInfo(decode_server_info(payload)?),
        NAT_FRAMEOFDATA => Packet::Frame(Box::new(decode_frame(payload, version)?)),
        other => Packet::Other(other),
    })
}
