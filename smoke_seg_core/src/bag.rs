//! rosbag2 bags with MCAP storage (the Jazzy default), read and written.
//!
//! A bag is a directory with `metadata.yaml` (`rosbag2_bagfile_information`, version 9) and one
//! or more `.mcap` files; a directory without `metadata.yaml`, or a bare `.mcap`, is read too.
//! Damage is reported, not fatal: a truncated file yields the messages before the damage, and a
//! file that `metadata.yaml` names but that is missing is skipped with a warning naming it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{} does not exist; pass a rosbag2 bag directory or an .mcap file", .0.display())]
    NotFound(PathBuf),
    #[error("{}: {message}", path.display())]
    Metadata { path: PathBuf, message: String },
    #[error("bag {} has no readable .mcap file (missing: {missing})", bag.display())]
    NoFiles { bag: PathBuf, missing: String },
    #[error("cannot read {}: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error("{} already exists; remove it or choose another --out", .0.display())]
    OutputExists(PathBuf),
    #[error("cannot write bag {}: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

/// One message as stored: its topic, ROS type, times (ns) and CDR bytes.
#[derive(Debug, Clone)]
pub struct BagMessage {
    pub topic: String,
    pub type_name: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    /// The channel's schema (`ros2msg` text), to copy the topic into another bag.
    pub schema: Option<(String, String, Vec<u8>)>,
}

/// Something wrong with the input that did not stop the reading.
#[derive(Debug, Clone, PartialEq)]
pub enum Damage {
    MissingFile(PathBuf),
    Truncated { file: PathBuf, after_messages: u64, message: String },
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Damage::MissingFile(p) => write!(f, "metadata.yaml names {}, which is missing; skipped it", p.display()),
            Damage::Truncated { file, after_messages, message } => write!(
                f,
                "{} is damaged after {after_messages} messages ({message}); the messages before the damage were used",
                file.display()
            ),
        }
    }
}

/// A bag to read: its files in order.
pub struct BagSource {
    pub path: PathBuf,
    pub files: Vec<PathBuf>,
    pub damage: Vec<Damage>,
    /// The longest record read ([`MAX_RECORD_BYTES`] unless set lower).
    pub record_limit: usize,
}

impl BagSource {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        if !path.exists() {
            return Err(BagError::NotFound(path.into()));
        }
        if path.is_file() {
            let files = vec![path.into()];
            return Ok(BagSource { path: path.into(), files, damage: vec![], record_limit: MAX_RECORD_BYTES });
        }
        let meta = path.join("metadata.yaml");
        let mut damage = Vec::new();
        let listed: Vec<PathBuf> = if meta.is_file() {
            let md = |message: String| BagError::Metadata { path: meta.clone(), message };
            let text = std::fs::read_to_string(&meta).map_err(|e| md(e.to_string()))?;
            let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).map_err(|e| md(e.to_string()))?;
            let info =
                v.get("rosbag2_bagfile_information").ok_or_else(|| md("no rosbag2_bagfile_information".into()))?;
            let files = info
                .get("relative_file_paths")
                .and_then(|f| f.as_sequence())
                .ok_or_else(|| md("no relative_file_paths".into()))?;
            files.iter().filter_map(|f| f.as_str()).map(|f| path.join(f)).collect()
        } else {
            let mut v: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| BagError::Read { path: path.into(), message: e.to_string() })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            v.sort();
            v
        };
        let (files, missing): (Vec<PathBuf>, Vec<PathBuf>) = listed.into_iter().partition(|f| f.is_file());
        damage.extend(missing.iter().cloned().map(Damage::MissingFile));
        if files.is_empty() {
            let missing = missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ");
            return Err(BagError::NoFiles {
                bag: path.into(),
                missing: if missing.is_empty() { "none listed".into() } else { missing },
            });
        }
        Ok(BagSource { path: path.into(), files, damage, record_limit: MAX_RECORD_BYTES })
    }

    /// One pass over the bag: each topic's type and message count, and the first and last log
    /// time. (Bags cut short have no summary section, so this reads the messages.)
    pub fn scan(&mut self) -> Result<BagInventory, BagError> {
        let mut inv = BagInventory::default();
        self.for_each(|m| -> Result<(), std::convert::Infallible> {
            let t = inv.topics.entry(m.topic).or_insert((m.type_name, 0));
            t.1 += 1;
            inv.span = Some(inv.span.map_or((m.log_time, m.log_time), |(a, b)| (a.min(m.log_time), b.max(m.log_time))));
            Ok(())
        })?
        .ok();
        Ok(inv)
    }

    /// Records damage once, however many passes read the same file.
    fn record(&mut self, d: Damage) {
        if !self.damage.contains(&d) {
            self.damage.push(d);
        }
    }

    /// Calls `f` for every message in file order, streaming each file (a record at a time, not
    /// the whole file in memory). A damaged file stops at the damage (recorded in
    /// `self.damage`); reading goes on with the next file. `f` returning an error stops all.
    pub fn for_each<E>(&mut self, mut f: impl FnMut(BagMessage) -> Result<(), E>) -> Result<Result<(), E>, BagError> {
        for file in self.files.clone() {
            let read_err = |e: std::io::Error| BagError::Read { path: file.clone(), message: e.to_string() };
            let handle = File::open(&file).map_err(read_err)?;
            let len = handle.metadata().map_err(read_err)?.len();
            let src = BufReader::with_capacity(READ_BUFFER_BYTES, handle);
            let (n, outcome) = read_messages(src, len, self.record_limit, &mut f);
            match outcome {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Ok(Err(e)),
                Err(message) => self.record(Damage::Truncated { file: file.clone(), after_messages: n, message }),
            }
        }
        Ok(Ok(()))
    }
}

/// The read buffer of a bag file: the reader asks for a record header, then its body.
const READ_BUFFER_BYTES: usize = 1 << 20;

/// The longest record read, chunks and the records inside them included: rosbag2 writes chunks
/// of a few MiB, and one image message (at most the node's `max_message_bytes`, 64 MiB by
/// default) fits four times. A record that claims more is damage, found before any allocation
/// of its size (the MCAP reader sizes its buffers by what a record's header claims).
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Whether the length-prefixed fields of a schema, channel or message record lie within it:
/// schema: id, name, encoding, data; channel: id, schema id, topic, message encoding, a map of
/// strings; message: four fixed fields, then its data.
fn fields_fit(opcode: u8, body: &[u8]) -> bool {
    let len_at = |at: usize| -> Option<usize> {
        let b: [u8; 4] = body.get(at..at + 4)?.try_into().ok()?;
        usize::try_from(u32::from_le_bytes(b)).ok()
    };
    // a u32 length and that many bytes at `at`, within `end`: where the next field starts
    let field = |at: usize, end: usize| -> Option<usize> {
        let next = at.checked_add(4)?.checked_add(len_at(at)?)?;
        (next <= end).then_some(next)
    };
    let end = body.len();
    match opcode {
        mcap::records::op::SCHEMA => field(2, end).and_then(|a| field(a, end)).and_then(|a| field(a, end)).is_some(),
        mcap::records::op::CHANNEL => field(4, end).and_then(|a| field(a, end)).is_some_and(|map| {
            let Some(map_end) = field(map, end) else { return false };
            let mut at = map + 4;
            while at < map_end {
                match field(at, map_end) {
                    Some(next) => at = next,
                    None => return false,
                }
            }
            true
        }),
        _ => end >= 22,
    }
}

/// Every message of one MCAP file (`len` bytes read from `src`), in order, through `f`: how
/// many, and `Err` with the damage that stopped the reading (the messages before it were
/// delivered). No read asks for more than the file has left, so a record claiming more is
/// found short, not allocated.
fn read_messages<E>(
    mut src: impl Read,
    len: u64,
    record_limit: usize,
    f: &mut impl FnMut(BagMessage) -> Result<(), E>,
) -> (u64, Result<Result<(), E>, String>) {
    use mcap::records::{op, Record};
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(record_limit).with_validate_chunk_crcs(true),
    );
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16)> = BTreeMap::new();
    let (mut pos, mut n) = (0u64, 0u64);
    while let Some(event) = reader.next_event() {
        let record = match event {
            Err(e) => return (n, Err(e.to_string())),
            Ok(LinearReadEvent::ReadRequest(want)) => {
                let left = usize::try_from(len.saturating_sub(pos)).unwrap_or(usize::MAX);
                let got = match read_some(&mut src, reader.insert(want.min(left))) {
                    Ok(got) => got,
                    Err(e) => return (n, Err(format!("reading failed after {pos} bytes: {e}"))),
                };
                // 0 tells the reader the file ended
                reader.notify_read(got);
                pos += got as u64;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                // only the records replay uses are parsed, and only once their length-prefixed
                // fields fit the record (the parser reserves what a prefix claims)
                if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                    continue;
                }
                if !fields_fit(opcode, data) {
                    return (n, Err(format!("a record (opcode {opcode:#04x}) has a field longer than itself")));
                }
                match mcap::parse_record(opcode, data) {
                    Ok(r) => r.into_owned(),
                    Err(e) => return (n, Err(e.to_string())),
                }
            }
        };
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                channels.insert(c.id, (c.topic, c.schema_id));
            }
            Record::Message { header, data } => {
                let Some((topic, schema_id)) = channels.get(&header.channel_id) else {
                    return (n, Err(format!("a message on channel {}, which no record declared", header.channel_id)));
                };
                n += 1;
                let schema = schemas.get(schema_id).cloned();
                let msg = BagMessage {
                    topic: topic.clone(),
                    type_name: schema.as_ref().map(|s| s.0.clone()).unwrap_or_default(),
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                    schema,
                };
                if let Err(e) = f(msg) {
                    return (n, Ok(Err(e)));
                }
            }
            _ => {}
        }
    }
    (n, Ok(Ok(())))
}

/// One read into `buf` (fewer bytes than asked is fine; 0: the end), retried when interrupted.
fn read_some(src: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match src.read(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            other => return other,
        }
    }
}

/// What [`BagSource::scan`] found: topic -> (type, message count), and the log-time span.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct BagInventory {
    pub topics: BTreeMap<String, (String, u64)>,
    pub span: Option<(u64, u64)>,
}

struct TopicOut {
    channel: u16,
    type_name: String,
    count: u64,
}

/// Writes a rosbag2 bag: `<dir>/<dir name>_0.mcap` (profile `ros2`, `cdr` channels, `ros2msg`
/// schemas) and `<dir>/metadata.yaml` on [`BagWriter::finish`].
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    writer: mcap::Writer<BufWriter<File>>,
    topics: BTreeMap<String, TopicOut>,
    sequence: u32,
    start: Option<u64>,
    end: u64,
}

impl BagWriter {
    pub fn create(dir: &Path) -> Result<Self, BagError> {
        if dir.exists() && std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
            return Err(BagError::OutputExists(dir.into()));
        }
        let werr = |e: String| BagError::Write { path: dir.into(), message: e };
        std::fs::create_dir_all(dir).map_err(|e| werr(e.to_string()))?;
        let stem = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "bag".into());
        let file_name = format!("{stem}_0.mcap");
        let file = File::create(dir.join(&file_name)).map_err(|e| werr(e.to_string()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("smoke_seg ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| werr(e.to_string()))?;
        Ok(BagWriter { dir: dir.into(), file_name, writer, topics: BTreeMap::new(), sequence: 0, start: None, end: 0 })
    }

    fn werr(&self, message: String) -> BagError {
        BagError::Write { path: self.dir.clone(), message }
    }

    /// Declares a topic with its type and `ros2msg` schema text (once per topic).
    pub fn add_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_encoding: &str,
        schema: &[u8],
    ) -> Result<(), BagError> {
        if self.topics.contains_key(topic) {
            return Ok(());
        }
        let schema_id =
            self.writer.add_schema(type_name, schema_encoding, schema).map_err(|e| self.werr(e.to_string()))?;
        let channel =
            self.writer.add_channel(schema_id, topic, "cdr", &BTreeMap::new()).map_err(|e| self.werr(e.to_string()))?;
        self.topics.insert(topic.into(), TopicOut { channel, type_name: type_name.into(), count: 0 });
        Ok(())
    }

    /// Declares a topic of one of the project's known types, with its schema from `smoke_seg_msgs`.
    pub fn add_known_topic(&mut self, topic: &str, type_name: &str) -> Result<(), BagError> {
        let schema = smoke_seg_msgs::schema::mcap_schema(type_name)
            .ok_or_else(|| self.werr(format!("no schema for {type_name}")))?;
        self.add_topic(topic, type_name, "ros2msg", schema.as_bytes())
    }

    pub fn has_topic(&self, topic: &str) -> bool {
        self.topics.contains_key(topic)
    }

    /// Writes one CDR message (with its encapsulation header) on a declared topic.
    pub fn write(&mut self, topic: &str, log_time: u64, publish_time: u64, data: &[u8]) -> Result<(), BagError> {
        let Some(t) = self.topics.get_mut(topic) else {
            return Err(BagError::Write { path: self.dir.clone(), message: format!("topic {topic} was not declared") });
        };
        t.count += 1;
        let channel_id = t.channel;
        self.sequence += 1;
        self.start = Some(self.start.map_or(log_time, |s| s.min(log_time)));
        self.end = self.end.max(log_time);
        let header = mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time, publish_time };
        self.writer.write_to_known_channel(&header, data).map_err(|e| self.werr(e.to_string()))
    }

    /// Encodes and writes a message of a known type.
    pub fn write_msg<M: smoke_seg_msgs::RosMessage>(
        &mut self,
        topic: &str,
        log_time: u64,
        msg: &M,
    ) -> Result<(), BagError> {
        if !self.has_topic(topic) {
            self.add_known_topic(topic, &M::type_name())?;
        }
        let bytes = smoke_seg_msgs::encode(msg).map_err(|e| self.werr(e.to_string()))?;
        self.write(topic, log_time, log_time, &bytes)
    }

    /// Finishes the MCAP file and writes `metadata.yaml`. Returns message counts by topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, BagError> {
        self.writer.finish().map_err(|e| self.werr(e.to_string()))?;
        let start = self.start.unwrap_or(0);
        let duration = self.end.saturating_sub(start);
        let total: u64 = self.topics.values().map(|t| t.count).sum();
        let topics: Vec<serde_yaml_ng::Value> = self
            .topics
            .iter()
            .map(|(name, t)| {
                serde_yaml_ng::to_value(serde_json::json!({
                    "topic_metadata": {
                        "name": name,
                        "type": t.type_name,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": [],
                        "type_description_hash": "",
                    },
                    "message_count": t.count,
                }))
                .unwrap_or_default()
            })
            .collect();
        let meta = serde_json::json!({
            "rosbag2_bagfile_information": {
                "version": 9,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": total,
                "topics_with_message_count": topics,
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.file_name],
                "files": [{
                    "path": self.file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }],
                "custom_data": {},
                "ros_distro": "jazzy",
            }
        });
        let text = serde_yaml_ng::to_string(&meta).map_err(|e| self.werr(e.to_string()))?;
        smoke_seg_infer::files::write_bytes_atomic(&self.dir.join("metadata.yaml"), text)
            .map_err(|e| self.werr(e.to_string()))?;
        Ok(self.topics.into_iter().map(|(k, t)| (k, t.count)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bag of `frames` small Images written by [`BagWriter`] into a scratch folder named for
    /// `test` (removed again), as bytes of its .mcap.
    fn mcap_bytes(test: &str, frames: u64) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("smoke_seg_bag_{test}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(&dir).expect("create");
        for t in 0..frames {
            let img = smoke_seg_msgs::sensor_msgs::Image {
                width: 2,
                height: 1,
                encoding: "mono8".into(),
                step: 2,
                data: vec![1, 2],
                ..Default::default()
            };
            w.write_msg("/cam/image_raw", t + 1, &img).expect("write");
        }
        w.finish().expect("finish");
        let file = std::fs::read_dir(&dir)
            .expect("dir")
            .filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|x| x == "mcap"));
        let bytes = std::fs::read(file.expect("mcap")).expect("read");
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    }

    #[test]
    fn a_record_claiming_more_than_the_limit_is_damage_found_before_any_allocation() {
        let good = mcap_bytes("limit", 3);
        let count = |bytes: &[u8]| {
            let mut seen = 0;
            let (n, outcome) =
                read_messages(bytes, bytes.len() as u64, MAX_RECORD_BYTES, &mut |_m: BagMessage| -> Result<(), ()> {
                    seen += 1;
                    Ok(())
                });
            (n, seen, outcome.map(|r| r.is_ok()))
        };
        assert_eq!(count(&good), (3, 3, Ok(true)));
        // the file cut after its first 3 records (header, schema, channel...), then a record of
        // an unknown opcode claiming 2^61 bytes (the MCAP reader would reserve them and panic)
        let mut bad = good[..good.len() / 2].to_vec();
        bad.push(0x6d);
        bad.extend_from_slice(&(1u64 << 61).to_le_bytes());
        bad.extend_from_slice(&[0; 64]);
        let (n, seen, outcome) = count(&bad);
        assert_eq!(n, seen);
        assert!(outcome.is_err(), "damage, not a panic or an allocation: {outcome:?}");
        // the first chunk patched to claim 1 GiB uncompressed: refused the same way
        let mut at = 8;
        while good[at] != 0x06 {
            let len = u64::from_le_bytes(good[at + 1..at + 9].try_into().expect("len"));
            at += 9 + len as usize;
        }
        let mut big = good.clone();
        big[at + 9 + 16..at + 9 + 24].copy_from_slice(&(1u64 << 30).to_le_bytes());
        let (_, _, outcome) = count(&big);
        assert!(outcome.is_err(), "{outcome:?}");
    }

    /// A file read a few bytes at a time, interrupted every other call, failing after `fail_at`
    /// bytes: what a slow, signalled or failing disk gives.
    struct Trickle<'a> {
        bytes: &'a [u8],
        pos: usize,
        calls: usize,
        fail_at: usize,
    }

    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.calls += 1;
            if self.calls.is_multiple_of(2) {
                return Err(std::io::ErrorKind::Interrupted.into());
            }
            if self.pos >= self.fail_at {
                return Err(std::io::Error::other("disk gone"));
            }
            let n = buf.len().min(5).min(self.bytes.len() - self.pos);
            buf[..n].copy_from_slice(&self.bytes[self.pos..self.pos + n]);
            self.pos += n;
            Ok(n)
        }
    }

    #[test]
    fn a_file_read_in_short_interrupted_pieces_gives_every_message_and_a_failing_read_is_damage() {
        let good = mcap_bytes("trickle", 4);
        let read = |src: &mut dyn std::io::Read| {
            let mut seen = Vec::new();
            let (n, outcome) = read_messages(src, good.len() as u64, MAX_RECORD_BYTES, &mut |m: BagMessage| {
                seen.push((m.topic, m.log_time, m.data));
                Ok::<(), ()>(())
            });
            (n, seen, outcome.map(|r| r.is_ok()))
        };
        let whole = read(&mut &good[..]);
        assert_eq!((whole.0, whole.1.len(), whole.2.clone()), (4, 4, Ok(true)));
        let mut slow = Trickle { bytes: &good, pos: 0, calls: 0, fail_at: usize::MAX };
        assert_eq!(read(&mut slow), whole, "the same messages, a few bytes a read");
        // failing inside the header record, before the chunk that holds the messages
        let mut failing = Trickle { bytes: &good, pos: 0, calls: 0, fail_at: 20 };
        let (n, seen, outcome) = read(&mut failing);
        assert!(n == 0 && seen.is_empty(), "{n} messages before the failure");
        assert!(outcome.as_ref().is_err_and(|e| e.contains("disk gone")), "{outcome:?}");
    }

    #[test]
    fn a_string_longer_than_its_record_is_damage_not_an_allocation_of_its_claimed_size() {
        // a channel record: id, schema id, topic (claiming 2.5 GB), message encoding, metadata
        let mut channel = vec![1, 0, 1, 0];
        channel.extend_from_slice(&2_560_527_731u32.to_le_bytes());
        channel.extend_from_slice(b"/cam");
        assert!(!fields_fit(0x04, &channel));
        let mut ok = vec![1, 0, 1, 0];
        for s in [&b"/cam"[..], b"cdr"] {
            ok.extend_from_slice(&(s.len() as u32).to_le_bytes());
            ok.extend_from_slice(s);
        }
        ok.extend_from_slice(&0u32.to_le_bytes());
        assert!(fields_fit(0x04, &ok), "a sound channel");
        let mut bad_map = ok.clone();
        let n = bad_map.len();
        bad_map[n - 4..].copy_from_slice(&9u32.to_le_bytes());
        bad_map.extend_from_slice(&[5, 0, 0, 0, b'k']);
        assert!(!fields_fit(0x04, &bad_map), "a map entry longer than the map");
        // a schema: id, name, encoding, data
        let mut schema = vec![1, 0];
        for s in [&b"sensor_msgs/msg/Image"[..], b"ros2msg", b"uint32 height"] {
            schema.extend_from_slice(&(s.len() as u32).to_le_bytes());
            schema.extend_from_slice(s);
        }
        assert!(fields_fit(0x03, &schema));
        let n = schema.len();
        assert!(!fields_fit(0x03, &schema[..n - 1]), "data cut short");
    }
}
