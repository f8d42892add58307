//! The MCAP side of a recording: one schema per message type, one channel per topic, every
//! message as its fixed-layout bytes (`shm_types::MessageBytes`).
//!
//! Schema: name = the iceoryx2 type name (`stairdog.BodyState.v1`), encoding
//! [`SCHEMA_ENCODING`], data = a text naming the Rust type, its size and the header layout (the
//! fields are `shm_types/src/messages.rs`). Messages: encoding [`MESSAGE_ENCODING`], log and
//! publish time = the header's `t_publish_ns` (CLOCK_MONOTONIC, one clock for every process of
//! the machine), sequence = the publisher's `seq`. `mcap info` and Foxglove list every channel
//! and count; decoding the payload needs the Rust type (`stairdog replay` does).

use anyhow::{Context, Result};
use shm_types::{Header, MessageBytes};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Schema encoding of every stairdog message type.
pub const SCHEMA_ENCODING: &str = "stairdog.repr_c";
/// Message encoding: the `#[repr(C)]` value's bytes, little-endian.
pub const MESSAGE_ENCODING: &str = "stairdog.repr_c.le";

pub struct McapSink {
    w: mcap::Writer<BufWriter<File>>,
}

impl McapSink {
    /// Creates the file.
    pub fn create(path: &Path) -> Result<McapSink> {
        let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let w = mcap::WriteOptions::new()
            .compression(None)
            .profile("stairdog")
            .create(BufWriter::with_capacity(1 << 20, f))
            .with_context(|| format!("starting the MCAP file {}", path.display()))?;
        Ok(McapSink { w })
    }

    /// Registers the channel of `topic` (and its type's schema, once); returns its id.
    pub fn channel<T: MessageBytes>(&mut self, topic: &str) -> Result<u16> {
        let schema = format!(
            "rust type: shm_types::{}\nsize_bytes: {}\nlayout: #[repr(C)], no padding, little-endian; fields in shm_types/src/messages.rs\nheader (offset 0): tick u64, t_sensor_ns u64, t_publish_ns u64, seq u64, compute_ns u64\n",
            T::TYPE_NAME,
            std::mem::size_of::<T>()
        );
        let id = self
            .w
            .add_schema(T::TYPE_NAME, SCHEMA_ENCODING, schema.as_bytes())
            .context("adding an MCAP schema")?;
        self.w
            .add_channel(id, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .with_context(|| format!("adding the MCAP channel {topic}"))
    }

    /// Writes one message.
    pub fn write(&mut self, channel: u16, h: &Header, bytes: &[u8]) -> Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: h.seq as u32,
            log_time: h.t_publish_ns,
            publish_time: h.t_publish_ns,
        };
        self.w
            .write_to_known_channel(&header, bytes)
            .context("writing an MCAP message")
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<()> {
        self.w.finish().context("finishing the MCAP file")?;
        Ok(())
    }
}
