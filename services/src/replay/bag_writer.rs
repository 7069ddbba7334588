//! Writing small ROS 1 bags v2.0, the container [`super::Recording`]
//! reads: connections and messages in chunks, the bag header placing the
//! index section at the end of the file, and no index section (the reader
//! needs none). For test recordings and the damaged copies made of them.

/// The first line of every bag.
pub const BAG_MAGIC: &[u8] = b"#ROSBAG V2.0\n";

/// Builds a bag record by record; [`BagWriter::bytes`] gives the file.
#[derive(Debug, Default)]
pub struct BagWriter {
    chunks: Vec<Vec<u8>>,
    open_chunk: Vec<u8>,
    connections: u32,
    compression: Option<&'static str>,
}

impl BagWriter {
    /// An empty bag.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declares connection `id` on `topic`, of message type `type_name`
    /// whose definition has the MD5 `md5`.
    pub fn connection(&mut self, id: u32, topic: &str, type_name: &str, md5: &str) -> &mut Self {
        let mut data = Vec::new();
        for (name, value) in [("topic", topic), ("type", type_name), ("md5sum", md5)] {
            data.extend(field(name, value.as_bytes()));
        }
        data.extend(field("message_definition", b""));
        self.open_chunk.extend(record(
            &[
                ("op", &[0x07]),
                ("conn", &id.to_le_bytes()),
                ("topic", topic.as_bytes()),
            ],
            &data,
        ));
        self.connections += 1;
        self
    }

    /// Adds the serialised message `data` on connection `conn`, recorded
    /// at `time_ns`.
    pub fn message(&mut self, conn: u32, time_ns: u64, data: &[u8]) -> &mut Self {
        self.open_chunk.extend(record(
            &[
                ("op", &[0x02]),
                ("conn", &conn.to_le_bytes()),
                ("time", &bag_time(time_ns)),
            ],
            data,
        ));
        self
    }

    /// Ends the current chunk; the next records go into a new one.
    pub fn end_chunk(&mut self) -> &mut Self {
        if !self.open_chunk.is_empty() {
            self.chunks.push(std::mem::take(&mut self.open_chunk));
        }
        self
    }

    /// Marks every chunk as compressed with `compression` (their bytes
    /// stay as they are), to test the refusal of what the reader does not
    /// inflate.
    pub fn claim_compression(&mut self, compression: &'static str) -> &mut Self {
        self.compression = Some(compression);
        self
    }

    /// The bag's bytes.
    pub fn bytes(&mut self) -> Vec<u8> {
        self.end_chunk();
        let compression = self.compression.unwrap_or("none");
        let chunks: Vec<u8> = self
            .chunks
            .iter()
            .flat_map(|chunk| {
                record(
                    &[
                        ("op", &[0x05]),
                        ("compression", compression.as_bytes()),
                        ("size", &(chunk.len() as u32).to_le_bytes()),
                    ],
                    chunk,
                )
            })
            .collect();
        let header = |index_pos: u64| {
            record(
                &[
                    ("op", &[0x03]),
                    ("index_pos", &index_pos.to_le_bytes()),
                    ("conn_count", &self.connections.to_le_bytes()),
                    ("chunk_count", &(self.chunks.len() as u32).to_le_bytes()),
                ],
                // The header record's data is padding (ASCII spaces).
                &[b' '; 64],
            )
        };
        let index_pos = (BAG_MAGIC.len() + header(0).len() + chunks.len()) as u64;
        let mut out = BAG_MAGIC.to_vec();
        out.extend(header(index_pos));
        out.extend(chunks);
        out
    }
}

/// One record: `u32 header_len, header fields, u32 data_len, data`.
fn record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let header: Vec<u8> = fields
        .iter()
        .flat_map(|(name, value)| field(name, value))
        .collect();
    let mut out = (header.len() as u32).to_le_bytes().to_vec();
    out.extend(header);
    out.extend((data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out
}

/// One header field: `u32 length, name=value`.
fn field(name: &str, value: &[u8]) -> Vec<u8> {
    let mut out = ((name.len() + 1 + value.len()) as u32)
        .to_le_bytes()
        .to_vec();
    out.extend_from_slice(name.as_bytes());
    out.push(b'=');
    out.extend_from_slice(value);
    out
}

/// A ROS 1 `time`: `u32` seconds, `u32` nanoseconds.
pub fn bag_time(time_ns: u64) -> Vec<u8> {
    let mut out = ((time_ns / 1_000_000_000) as u32).to_le_bytes().to_vec();
    out.extend(((time_ns % 1_000_000_000) as u32).to_le_bytes());
    out
}
