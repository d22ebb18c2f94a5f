//! The sensor board's serial wire protocol, version 1.
//!
//! Each frame is a payload, COBS-encoded (so it contains no zero byte) and terminated by a
//! single `0x00` delimiter. A receiver that sees garbage therefore resynchronizes at the
//! next delimiter. The payload (little endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 1 | protocol version, `1` |
//! | 1 | 1 | kind: `1` boot (firmware just started: counters restart), `2` reading, `3` parasitic |
//! | 2 | 4 | board clock at the end of the gate, µs (`u32`, wraps every 71.6 min; the host unwraps) |
//! | 6 | 4 | round counter (`u32`, 0 after boot) |
//! | 10 | 2 | step in the switching schedule (`u16`) |
//! | 12 | 4 | timer frequency, Hz (the input-capture timer that times the NE555 output) |
//! | 16 | 2 | NE555 periods timed per reading |
//! | 18 | 1 | `n`: channels (sub-sensors measured in parallel in this step; 0 for boot) |
//! | 19 | 4·n | raw counts: timer ticks that `periods` NE555 periods took, per channel |
//! | 19+4n | 4 | CRC-32 (ISO-HDLC) of bytes `0 .. 19+4n` |
//!
//! The NE555 frequency of a channel is `periods · timer_hz / ticks`. Timing whole periods
//! with a fast timer, as a microcontroller's input capture does, resolves a reading to
//! about one timer tick. Counting periods in a fixed gate would quantize it to a whole
//! period, 10 % at the paper's 8 Hz round rate.
//!
//! A `parasitic` frame carries, once per round, the counts read on two unconnected pads;
//! the host subtracts that capacitance from every reading of the round.

use crc::{CRC_32_ISO_HDLC, Crc, Table};

/// The protocol version this codec speaks.
pub const VERSION: u8 = 1;
/// The frame delimiter.
pub const DELIMITER: u8 = 0;
/// The longest encoded frame a decoder accepts before it declares garbage and resyncs.
pub const MAX_ENCODED_LEN: usize = 1100;
/// The most channels a frame may carry.
pub const MAX_CHANNELS: usize = 255;

const HEADER_LEN: usize = 19;
/// Slice-by-16 tables (16 KiB) rather than the crate's default byte-at-a-time one: the
/// board stage checks every frame's CRC at full replay speed.
const CRC32: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISO_HDLC);

/// What a frame reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// The firmware (re)started: round and step counters begin again.
    Boot,
    /// One step of the switching schedule was measured.
    Reading,
    /// The parasitic-capacitance pads were measured.
    Parasitic,
}

impl FrameKind {
    fn code(self) -> u8 {
        match self {
            FrameKind::Boot => 1,
            FrameKind::Reading => 2,
            FrameKind::Parasitic => 3,
        }
    }

    fn from_code(code: u8) -> Option<FrameKind> {
        match code {
            1 => Some(FrameKind::Boot),
            2 => Some(FrameKind::Reading),
            3 => Some(FrameKind::Parasitic),
            _ => None,
        }
    }
}

/// One decoded frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BoardFrame {
    /// What it reports.
    pub kind: FrameKind,
    /// The board's µs clock at the end of the gate (wrapping).
    pub device_time_us: u32,
    /// The round counter.
    pub round: u32,
    /// The step within the round.
    pub step: u16,
    /// The input-capture timer's frequency, Hz.
    pub timer_hz: u32,
    /// NE555 periods timed per reading.
    pub periods: u16,
    /// Timer ticks the periods took, per channel.
    pub counts: Vec<u32>,
}

impl BoardFrame {
    /// The NE555 frequency of channel `i`, Hz (`periods · timer_hz / ticks`).
    pub fn frequency_hz(&self, i: usize) -> Option<f64> {
        let ticks = *self.counts.get(i)?;
        (ticks > 0).then(|| f64::from(self.periods) * f64::from(self.timer_hz) / f64::from(ticks))
    }

    /// The frame's payload (before COBS), with its CRC.
    pub fn payload(&self) -> Vec<u8> {
        let n = self.counts.len().min(MAX_CHANNELS);
        let mut p = Vec::with_capacity(HEADER_LEN + 4 * n + 4);
        p.push(VERSION);
        p.push(self.kind.code());
        p.extend_from_slice(&self.device_time_us.to_le_bytes());
        p.extend_from_slice(&self.round.to_le_bytes());
        p.extend_from_slice(&self.step.to_le_bytes());
        p.extend_from_slice(&self.timer_hz.to_le_bytes());
        p.extend_from_slice(&self.periods.to_le_bytes());
        p.push(n as u8);
        for c in &self.counts[..n] {
            p.extend_from_slice(&c.to_le_bytes());
        }
        let crc = CRC32.checksum(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        p
    }

    /// The frame as it goes on the wire: COBS-encoded payload plus the delimiter.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = cobs::encode_vec(&self.payload());
        out.push(DELIMITER);
        out
    }
}

/// Why a delimited chunk of bytes was not a frame.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The COBS encoding is invalid.
    #[error("invalid COBS encoding")]
    Cobs,
    /// Too short for a header and CRC.
    #[error("{0} bytes: too short for a frame")]
    TooShort(usize),
    /// No delimiter within the longest allowed frame.
    #[error("no delimiter within {0} bytes")]
    TooLong(usize),
    /// The CRC does not match (corrupted or dropped bytes).
    #[error("CRC mismatch")]
    Crc,
    /// A protocol version this build does not speak.
    #[error("protocol version {0}, this build speaks {VERSION}")]
    Version(u8),
    /// An unknown frame kind.
    #[error("unknown frame kind {0}")]
    Kind(u8),
    /// The channel count disagrees with the length.
    #[error("{channels} channels do not fit {len} bytes")]
    Length {
        /// Channels announced.
        channels: usize,
        /// Payload length.
        len: usize,
    },
}

/// Decodes one payload (already COBS-decoded).
pub fn decode_payload(p: &[u8]) -> Result<BoardFrame, FrameError> {
    if p.len() < HEADER_LEN + 4 {
        return Err(FrameError::TooShort(p.len()));
    }
    let (body, crc) = p.split_at(p.len() - 4);
    let expected = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    if CRC32.checksum(body) != expected {
        return Err(FrameError::Crc);
    }
    if body[0] != VERSION {
        return Err(FrameError::Version(body[0]));
    }
    let kind = FrameKind::from_code(body[1]).ok_or(FrameError::Kind(body[1]))?;
    let u32_at = |i: usize| u32::from_le_bytes([body[i], body[i + 1], body[i + 2], body[i + 3]]);
    let n = usize::from(body[18]);
    if body.len() != HEADER_LEN + 4 * n {
        return Err(FrameError::Length { channels: n, len: p.len() });
    }
    Ok(BoardFrame {
        kind,
        device_time_us: u32_at(2),
        round: u32_at(6),
        step: u16::from_le_bytes([body[10], body[11]]),
        timer_hz: u32_at(12),
        periods: u16::from_le_bytes([body[16], body[17]]),
        counts: body[HEADER_LEN..].chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
    })
}

/// What the decoder made of one delimited chunk.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Decoded {
    /// A valid frame.
    Frame(BoardFrame),
    /// A rejected run of bytes (including its delimiter, if any), and why.
    Rejected {
        /// How many bytes were discarded.
        bytes: usize,
        /// Why.
        error: FrameError,
    },
}

/// Counters of a decoder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Frames accepted.
    pub frames: u64,
    /// Chunks rejected.
    pub rejected: u64,
    /// Bytes discarded in rejected chunks.
    pub rejected_bytes: u64,
}

/// A streaming decoder: feed it bytes as they arrive, in any fragmentation.
#[derive(Clone, Debug, Default)]
pub struct BoardDecoder {
    buf: Vec<u8>,
    /// Bytes of an over-long chunk already discarded while waiting for its delimiter.
    overflow: usize,
    stats: DecoderStats,
}

impl BoardDecoder {
    /// A decoder with empty state.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes held waiting for a delimiter.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Feeds `bytes`; returns what every completed chunk decoded to, in order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Decoded> {
        let mut out = Vec::new();
        self.push_each(bytes, |d| out.push(d));
        out
    }

    /// Feeds `bytes`, handing what every completed chunk decoded to to `each`, in order:
    /// [`BoardDecoder::push`] without collecting them (the board stage's path, which would
    /// otherwise allocate a list per read).
    pub fn push_each(&mut self, mut bytes: &[u8], mut each: impl FnMut(Decoded)) {
        while let Some(end) = bytes.iter().position(|&b| b == DELIMITER) {
            self.hold(&bytes[..end]);
            bytes = &bytes[end + 1..];
            if let Some(d) = self.end_chunk() {
                each(d);
            }
        }
        self.hold(bytes);
    }

    /// Keeps a run of non-delimiter bytes, up to the longest frame; the rest is counted.
    fn hold(&mut self, run: &[u8]) {
        let kept = run.len().min(MAX_ENCODED_LEN.saturating_sub(self.buf.len()));
        self.buf.extend_from_slice(&run[..kept]);
        self.overflow += run.len() - kept;
    }

    /// A delimiter arrived: what the chunk held, if it was one.
    fn end_chunk(&mut self) -> Option<Decoded> {
        let out = if self.overflow > 0 {
            let bytes = self.buf.len() + self.overflow + 1;
            Some(self.reject(bytes, FrameError::TooLong(MAX_ENCODED_LEN)))
        } else if self.buf.is_empty() {
            // Back-to-back delimiters (e.g. a sender flushing a resync zero): not a frame,
            // but not garbage either.
            None
        } else {
            let n = self.buf.len() + 1;
            // In place, run by run: the chunk is not needed once decoded, and the crate's
            // `decode` feeds its streaming state machine one byte at a time.
            let decoded = match cobs::decode_in_place_report(&mut self.buf) {
                Ok(report) => decode_payload(&self.buf[..report.frame_size()]),
                Err(_) => Err(FrameError::Cobs),
            };
            Some(match decoded {
                Ok(frame) => {
                    self.stats.frames += 1;
                    Decoded::Frame(frame)
                }
                Err(error) => self.reject(n, error),
            })
        };
        self.buf.clear();
        self.overflow = 0;
        out
    }

    fn reject(&mut self, bytes: usize, error: FrameError) -> Decoded {
        self.stats.rejected += 1;
        self.stats.rejected_bytes += bytes as u64;
        Decoded::Rejected { bytes, error }
    }
}
