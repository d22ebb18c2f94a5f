//! XDF 1.0, the Lab Streaming Layer's file format, written: a file header, one header per
//! stream (XML: name, type, channels with labels and units, rate, format), sample chunks
//! of `double64` values with their timestamps (s), and per stream two clock offsets of zero
//! (the timestamps are already on one clock) and a footer with the first and last
//! timestamps and the sample count.
//!
//! Written here because no maintained Rust crate writes XDF (the `xdf` crate reads it);
//! the chunk layout follows the format's specification, and the tests read the files back
//! with pyxdf, the reader labs use.

use std::io::Write;

/// An XDF writing error.
#[derive(Debug, thiserror::Error)]
pub enum XdfError {
    /// The output failed.
    #[error("writing the XDF file: {0}")]
    Io(#[from] std::io::Error),
    /// A sample's value count is not the stream's channel count.
    #[error("stream {stream}: a sample has {got} values, the stream {channels} channels")]
    Shape {
        /// The stream's name.
        stream: String,
        /// Values given.
        got: usize,
        /// Channels declared.
        channels: usize,
    },
    /// A stream id that was never added.
    #[error("no XDF stream {0}")]
    NoStream(u32),
}

/// One channel of a stream.
#[derive(Clone, Debug, PartialEq)]
pub struct XdfChannel {
    /// Its label (`cell_12`, `m3_x`).
    pub label: String,
    /// Its unit (`pF`, `mm`), empty for none.
    pub unit: String,
    /// Its type (`Capacitance`, `Position`, `TrackId`).
    pub kind: String,
}

/// A stream's header.
#[derive(Clone, Debug, PartialEq)]
pub struct XdfStreamInfo {
    /// Its name.
    pub name: String,
    /// Its content type (`Capacitance`, `Mocap`).
    pub kind: String,
    /// Its source id (stable across files of one device).
    pub source_id: String,
    /// Nominal rate, Hz (0: irregular).
    pub nominal_srate: f64,
    /// The channels.
    pub channels: Vec<XdfChannel>,
    /// Extra `<desc>` entries, written as `<key>value</key>` under `<stretchcap>`.
    pub desc: Vec<(String, String)>,
}

struct Open {
    info: XdfStreamInfo,
    first: Option<f64>,
    last: Option<f64>,
    count: u64,
}

/// Writes an XDF file to `W`, stream by stream; [`XdfWriter::finish`] closes it.
pub struct XdfWriter<W: Write> {
    out: W,
    streams: Vec<Open>,
}

const FILE_HEADER: u16 = 1;
const STREAM_HEADER: u16 = 2;
const SAMPLES: u16 = 3;
const CLOCK_OFFSET: u16 = 4;
const STREAM_FOOTER: u16 = 6;

/// A variable-length integer: a byte saying how many bytes follow (1, 4 or 8), then them.
fn varlen(out: &mut Vec<u8>, n: u64) {
    if let Ok(b) = u8::try_from(n) {
        out.extend([1, b]);
    } else if let Ok(w) = u32::try_from(n) {
        out.push(4);
        out.extend(w.to_le_bytes());
    } else {
        out.push(8);
        out.extend(n.to_le_bytes());
    }
}

/// `text` with XML's five special characters escaped.
fn xml(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

impl<W: Write> XdfWriter<W> {
    /// Starts the file: the magic and the file header (`datetime`, ISO 8601).
    pub fn new(mut out: W, datetime: &str) -> Result<XdfWriter<W>, XdfError> {
        out.write_all(b"XDF:")?;
        let mut w = XdfWriter { out, streams: Vec::new() };
        let header =
            format!("<?xml version=\"1.0\"?><info><version>1.0</version><datetime>{}</datetime></info>", xml(datetime));
        w.chunk(FILE_HEADER, None, header.as_bytes())?;
        Ok(w)
    }

    fn chunk(&mut self, tag: u16, stream: Option<u32>, content: &[u8]) -> Result<(), XdfError> {
        let id_len = if stream.is_some() { 4 } else { 0 };
        let mut head = Vec::with_capacity(16);
        varlen(&mut head, (2 + id_len + content.len()) as u64);
        head.extend(tag.to_le_bytes());
        if let Some(id) = stream {
            head.extend(id.to_le_bytes());
        }
        self.out.write_all(&head)?;
        self.out.write_all(content)?;
        Ok(())
    }

    /// Declares a stream; returns its id for [`XdfWriter::samples`].
    pub fn add_stream(&mut self, info: XdfStreamInfo) -> Result<u32, XdfError> {
        let id = self.streams.len() as u32 + 1;
        let mut channels = String::new();
        for c in &info.channels {
            channels.push_str(&format!(
                "<channel><label>{}</label><unit>{}</unit><type>{}</type></channel>",
                xml(&c.label),
                xml(&c.unit),
                xml(&c.kind)
            ));
        }
        let desc: String = info.desc.iter().map(|(k, v)| format!("<{k}>{}</{k}>", xml(v))).collect();
        let header = format!(
            "<?xml version=\"1.0\"?><info><name>{}</name><type>{}</type><channel_count>{}</channel_count>\
             <nominal_srate>{}</nominal_srate><channel_format>double64</channel_format><source_id>{}</source_id>\
             <version>1.1</version><created_at>0</created_at><desc><channels>{channels}</channels>\
             <stretchcap>{desc}</stretchcap></desc></info>",
            xml(&info.name),
            xml(&info.kind),
            info.channels.len(),
            info.nominal_srate,
            xml(&info.source_id),
        );
        self.chunk(STREAM_HEADER, Some(id), header.as_bytes())?;
        self.streams.push(Open { info, first: None, last: None, count: 0 });
        Ok(id)
    }

    /// Writes `samples` (timestamp s, one value per channel) of stream `id` as one chunk.
    pub fn samples(&mut self, id: u32, samples: &[(f64, Vec<f64>)]) -> Result<(), XdfError> {
        if samples.is_empty() {
            return Ok(());
        }
        let stream = self.streams.get_mut((id as usize).wrapping_sub(1)).ok_or(XdfError::NoStream(id))?;
        let channels = stream.info.channels.len();
        let mut content = Vec::with_capacity(samples.len() * (9 + 8 * channels) + 9);
        varlen(&mut content, samples.len() as u64);
        for (t, values) in samples {
            if values.len() != channels {
                return Err(XdfError::Shape { stream: stream.info.name.clone(), got: values.len(), channels });
            }
            content.push(8);
            content.extend(t.to_le_bytes());
            for v in values {
                content.extend(v.to_le_bytes());
            }
            stream.first = Some(stream.first.map_or(*t, |f| f.min(*t)));
            stream.last = Some(stream.last.map_or(*t, |l| l.max(*t)));
        }
        stream.count += samples.len() as u64;
        self.chunk(SAMPLES, Some(id), &content)
    }

    /// Writes each stream's clock offsets and footer and returns the output.
    pub fn finish(mut self) -> Result<W, XdfError> {
        let ends: Vec<(u32, f64, f64, u64)> = self
            .streams
            .iter()
            .enumerate()
            .map(|(i, s)| (i as u32 + 1, s.first.unwrap_or(0.0), s.last.unwrap_or(0.0), s.count))
            .collect();
        for &(id, first, last, count) in &ends {
            for t in [first, last] {
                let mut content = Vec::with_capacity(16);
                content.extend(t.to_le_bytes());
                content.extend(0f64.to_le_bytes());
                self.chunk(CLOCK_OFFSET, Some(id), &content)?;
            }
            let footer = format!(
                "<?xml version=\"1.0\"?><info><first_timestamp>{first}</first_timestamp>\
                 <last_timestamp>{last}</last_timestamp><sample_count>{count}</sample_count>\
                 <clock_offsets><offset><time>{first}</time><value>0</value></offset>\
                 <offset><time>{last}</time><value>0</value></offset></clock_offsets></info>"
            );
            self.chunk(STREAM_FOOTER, Some(id), footer.as_bytes())?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn chunks_have_the_specified_layout() {
        let mut w = XdfWriter::new(Vec::new(), "2026-12-17T00:00:00Z").unwrap();
        let info = XdfStreamInfo {
            name: "a<b".into(),
            kind: "Capacitance".into(),
            source_id: "s".into(),
            nominal_srate: 0.0,
            channels: vec![XdfChannel { label: "c0".into(), unit: "pF".into(), kind: "Capacitance".into() }],
            desc: vec![],
        };
        let id = w.add_stream(info).unwrap();
        w.samples(id, &[(1.5, vec![2.0])]).unwrap();
        assert!(matches!(w.samples(id, &[(2.0, vec![1.0, 2.0])]), Err(XdfError::Shape { got: 2, .. })));
        let bytes = w.finish().unwrap();
        assert_eq!(&bytes[..4], b"XDF:");
        // The file header chunk: 1 length byte, length = tag + XML, tag 1.
        let len = bytes[5] as usize;
        assert_eq!((bytes[4], &bytes[6..8]), (1, &[1u8, 0][..]));
        let header = std::str::from_utf8(&bytes[8..6 + len]).unwrap();
        assert!(header.starts_with("<?xml") && header.ends_with("</info>"), "{header}");
        // The stream header (over 255 bytes: a 4-byte length), tag 2, stream id 1.
        let at = 6 + len;
        assert_eq!(bytes[at], 4);
        let len = u32::from_le_bytes([bytes[at + 1], bytes[at + 2], bytes[at + 3], bytes[at + 4]]) as usize;
        assert_eq!(&bytes[at + 5..at + 11], &[2, 0, 1, 0, 0, 0]);
        assert!(std::str::from_utf8(&bytes[at + 11..at + 5 + len]).unwrap().ends_with("</info>"));
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("<name>a&lt;b</name>") && text.contains("<unit>pF</unit>"));
        // The sample: count 1, timestamp bytes 8, t = 1.5, value 2.0.
        let mut sample = vec![1u8, 1, 8];
        sample.extend(1.5f64.to_le_bytes());
        sample.extend(2.0f64.to_le_bytes());
        assert!(bytes.windows(sample.len()).any(|w| w == sample.as_slice()));
        assert!(text.contains("<sample_count>1</sample_count>"));
    }
}
