//! Reading an APS MCAP log for `aps.read_log`: every channel's log times and, for the JSON
//! channels (`/aps/…`), the messages as one JSON array (the Python layer turns them into numpy
//! columns); the metadata records and the attachments. A file cut short (a killed recorder)
//! yields what its complete records hold, and says where it stopped.

use std::collections::BTreeMap;

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::{Failure, Kind, guarded};

/// One channel: topic, schema name, message encoding, log times (ns), the messages as a JSON
/// array (JSON channels only; else empty).
type ChannelData = (String, String, String, Vec<u64>, String);

/// The log: metadata records (name → key → value), attachments (name, media type, bytes),
/// channels, and why reading stopped early (`None`: read to the end).
type LogData<'py> = (
    BTreeMap<String, BTreeMap<String, String>>,
    Vec<(String, String, Bound<'py, PyBytes>)>,
    Vec<ChannelData>,
    Option<String>,
);

struct Channel {
    topic: String,
    schema: String,
    encoding: String,
    times: Vec<u64>,
    json: String,
}

/// Why a log's records stopped: a file that ends early (a recorder killed mid-mission: the
/// complete chunks before it are all read) is `Ok(why)`; a damaged one (a CRC that does not
/// match, a malformed record) is an error, never reported as merely truncated.
fn ended_early(path: &std::path::Path, e: mcap::McapError) -> Result<String, Failure> {
    match e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => {
            Ok(format!("the file ends early ({e})"))
        }
        other => Err(Failure::invalid(format!(
            "{} is damaged: {other} (a corrupt record, not a file cut short; the data up to it may be read with an MCAP stream reader)",
            path.display()
        ))),
    }
}

/// Reads the MCAP file at `path` (see `aps.read_log`).
#[pyfunction]
pub(crate) fn read_log_raw(py: Python<'_>, path: std::path::PathBuf) -> PyResult<LogData<'_>> {
    let (metadata, attachments, channels, stopped) = guarded(py, move || {
        let bytes = std::fs::read(&path).map_err(|e| {
            Failure::new(
                Kind::Io,
                format!("cannot read the log {}: {e}", path.display()),
            )
        })?;
        let not_mcap = |e: mcap::McapError| {
            Failure::invalid(format!("{} is not an MCAP file: {e}", path.display()))
        };
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(Failure::invalid(format!(
                "{} is not an MCAP file (it does not start with the MCAP magic bytes)",
                path.display()
            )));
        }
        let mut stopped = None;
        let mut metadata = BTreeMap::new();
        let mut attachments = Vec::new();
        // Metadata and attachments: the top-level records.
        for r in mcap::read::LinearReader::new(&bytes).map_err(not_mcap)? {
            match r {
                Ok(mcap::records::Record::Metadata(m)) => {
                    metadata.insert(m.name, m.metadata);
                }
                Ok(mcap::records::Record::Attachment { header, data, .. }) => {
                    attachments.push((header.name, header.media_type, data.into_owned()));
                }
                Ok(_) => {}
                Err(e) => {
                    stopped = Some(ended_early(&path, e)?);
                    break;
                }
            }
        }
        let mut channels: Vec<Channel> = Vec::new();
        let mut index: BTreeMap<u16, usize> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).map_err(not_mcap)? {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    let why = ended_early(&path, e)?;
                    stopped.get_or_insert(why);
                    break;
                }
            };
            let i = *index.entry(m.channel.id).or_insert_with(|| {
                channels.push(Channel {
                    topic: m.channel.topic.clone(),
                    schema: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    encoding: m.channel.message_encoding.clone(),
                    times: Vec::new(),
                    json: String::new(),
                });
                channels.len() - 1
            });
            let c = &mut channels[i];
            c.times.push(m.log_time);
            if c.encoding == "json" {
                let text = std::str::from_utf8(&m.data).map_err(|e| {
                    Failure::invalid(format!("a message on {} is not UTF-8 JSON: {e}", c.topic))
                })?;
                c.json.push(if c.json.is_empty() { '[' } else { ',' });
                c.json.push_str(text);
            }
        }
        let channels: Vec<ChannelData> = channels
            .into_iter()
            .map(|mut c| {
                if c.encoding == "json" {
                    if c.json.is_empty() {
                        c.json.push('[');
                    }
                    c.json.push(']');
                }
                (c.topic, c.schema, c.encoding, c.times, c.json)
            })
            .collect();
        Ok((metadata, attachments, channels, stopped))
    })?;
    let attachments = attachments
        .into_iter()
        .map(|(name, media, data)| (name, media, PyBytes::new(py, &data)))
        .collect();
    Ok((metadata, attachments, channels, stopped))
}
