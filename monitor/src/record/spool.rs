//! Encoding after the loop (docs/run-folder.md, "Recording"): the watch copies each recorded
//! sample and command as it is into blocks, the writer thread appends the blocks to a spool
//! file in the run folder, and once the loop has ended the writer encodes the CSVs, Parquet
//! files and run.mcap from it, the same rows as streaming would write, and removes it.
//!
//! Why: in a lockstep run the loop goes as fast as the plant and the controller can, and on a
//! small machine the encoding (decimal floats, protobuf, zstd) shares their cores; copying a
//! sample costs a few nanoseconds where encoding it costs microseconds. Memory stays bounded:
//! at most [`BLOCKS`] blocks of [`BLOCK`] bytes are in flight, and a watch that finds none free
//! waits for the writer (a recording stall, counted).

use shm_schema::{CtrlCommand, PlantSample, MAX_INPUTS, MAX_OUTPUTS};
use std::io::Read;
use std::mem::size_of;
use std::sync::mpsc;

/// How the recording is encoded: while the run goes on, or after the loop (`[record] encode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Encode {
    /// After the loop for a lockstep run without a live view, else streaming.
    #[default]
    Auto,
    /// Every file written as the run goes on (readable up to its last flush if the monitor
    /// is killed).
    Streaming,
    /// Samples and commands spooled as they are, the files encoded once the loop has ended.
    AfterLoop,
}

impl Encode {
    /// Whether a run in `lockstep` (or not), with a live view (or not), encodes after the loop.
    pub fn after_loop(self, lockstep: bool, live: bool) -> bool {
        match self {
            Self::Auto => lockstep && !live,
            Self::Streaming => false,
            Self::AfterLoop => true,
        }
    }
}

/// The spool file's name in the run folder (removed once encoded).
pub const FILE: &str = ".recording.spool";
/// Bytes of a block the watch fills before handing it to the writer.
pub const BLOCK: usize = 1 << 20;
/// Blocks in flight at most.
pub const BLOCKS: usize = 8;

const SAMPLE: u8 = b'S';
const COMMAND: u8 = b'C';

// The records are copied as bytes, so they must have no padding (every byte initialised):
// each size is the sum of its fields'.
const _: () = assert!(size_of::<PlantSample>() == 8 * (15 + 2 * MAX_OUTPUTS + MAX_INPUTS));
const _: () = assert!(size_of::<CtrlCommand>() == 8 * (5 + MAX_INPUTS) + 16);

fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: T is PlantSample or CtrlCommand, repr(C) without padding (asserted above), so
    // every one of its bytes is initialised.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

/// The watch's side: the block being filled and the blocks the writer gave back.
pub struct Filler {
    buf: Vec<u8>,
    free: mpsc::Receiver<Vec<u8>>,
    allocated: usize,
}

impl Filler {
    /// A filler whose blocks come back on `free`.
    pub fn new(free: mpsc::Receiver<Vec<u8>>) -> Self {
        Self { buf: Vec::with_capacity(BLOCK), free, allocated: 1 }
    }

    /// Appends a sample; a full block is returned for the writer.
    pub fn sample(&mut self, s: &PlantSample, stalls: &std::cell::Cell<u64>) -> Option<Vec<u8>> {
        self.put(SAMPLE, bytes_of(s), stalls)
    }

    pub fn command(&mut self, c: &CtrlCommand, stalls: &std::cell::Cell<u64>) -> Option<Vec<u8>> {
        self.put(COMMAND, bytes_of(c), stalls)
    }

    fn put(&mut self, tag: u8, bytes: &[u8], stalls: &std::cell::Cell<u64>) -> Option<Vec<u8>> {
        self.buf.push(tag);
        self.buf.extend_from_slice(bytes);
        (self.buf.len() >= BLOCK).then(|| {
            let next = match self.free.try_recv() {
                Ok(b) => b,
                Err(_) if self.allocated < BLOCKS => {
                    self.allocated += 1;
                    Vec::with_capacity(BLOCK + size_of::<PlantSample>() + 1)
                }
                Err(_) => {
                    stalls.set(stalls.get() + 1);
                    self.free.recv().unwrap_or_default()
                }
            };
            std::mem::replace(&mut self.buf, next)
        })
    }

    /// The block being filled, for the end of the run.
    pub fn rest(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }
}

/// One record read back from a spool: by value, as [`super::Record`] holds them (a box per
/// sample would be an allocation per sample).
#[allow(clippy::large_enum_variant)]
pub enum Spooled {
    Sample(PlantSample),
    Command(CtrlCommand),
}

/// The records of a spool, in the order the watch kept them; an error for a truncated or
/// foreign file.
pub fn read(
    mut r: impl Read,
    mut each: impl FnMut(Spooled) -> Result<(), String>,
) -> Result<(), String> {
    let mut tag = [0u8; 1];
    let mut body = vec![0u8; size_of::<PlantSample>().max(size_of::<CtrlCommand>())];
    loop {
        match r.read(&mut tag) {
            Ok(0) => return Ok(()),
            Ok(_) => {}
            Err(e) => return Err(e.to_string()),
        }
        let record = match tag[0] {
            SAMPLE => {
                let b = &mut body[..size_of::<PlantSample>()];
                r.read_exact(b).map_err(|e| format!("a truncated sample: {e}"))?;
                // SAFETY: every bit pattern is a valid PlantSample (integers, floats, arrays
                // of them), and read_unaligned copies whatever the alignment of `body`.
                Spooled::Sample(unsafe { std::ptr::read_unaligned(b.as_ptr().cast()) })
            }
            COMMAND => {
                let b = &mut body[..size_of::<CtrlCommand>()];
                r.read_exact(b).map_err(|e| format!("a truncated command: {e}"))?;
                // SAFETY: as for a sample.
                Spooled::Command(unsafe { std::ptr::read_unaligned(b.as_ptr().cast()) })
            }
            t => return Err(format!("not a spool record (tag {t})")),
        };
        each(record)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// What goes into the blocks comes back out, in order and bit for bit, across block
    /// boundaries; with no block given back, the filler allocates at most BLOCKS and then
    /// waits (a stall, counted), here on a writer thread that gives them back.
    #[test]
    fn a_spool_gives_back_every_record_in_order() {
        let (give, free) = mpsc::channel();
        let mut f = Filler::new(free);
        let stalls = Cell::new(0);
        let n = 3 * BLOCKS * BLOCK / size_of::<PlantSample>();
        let (to_writer, blocks) = mpsc::channel::<Vec<u8>>();
        let writer = std::thread::spawn(move || {
            let mut all = Vec::new();
            for mut b in blocks {
                all.extend_from_slice(&b);
                b.clear();
                let _ = give.send(b);
            }
            all
        });
        for k in 0..n as u64 {
            let s = PlantSample {
                seq: k,
                t: k as f64 * 1e-4,
                y: [k as f64; MAX_OUTPUTS],
                ..Default::default()
            };
            let c =
                CtrlCommand { answers_seq: k, u: [-(k as f64); MAX_INPUTS], ..Default::default() };
            for full in [f.sample(&s, &stalls), f.command(&c, &stalls)].into_iter().flatten() {
                to_writer.send(full).unwrap();
            }
        }
        to_writer.send(f.rest()).unwrap();
        drop(to_writer);
        let bytes = writer.join().unwrap();
        assert!(f.allocated <= BLOCKS, "{} blocks allocated", f.allocated);
        let mut k = 0u64;
        read(bytes.as_slice(), |r| {
            match r {
                Spooled::Sample(s) => assert!(s.seq == k && s.y[3] == k as f64, "sample {k}"),
                Spooled::Command(c) => {
                    assert!(c.answers_seq == k && c.u[0] == -(k as f64), "command {k}");
                    k += 1;
                }
            }
            Ok(())
        })
        .unwrap();
        assert_eq!(k, n as u64);
        assert!(read(&[b'X'][..], |_| Ok(())).is_err());
        assert!(read(&[SAMPLE, 1, 2][..], |_| Ok(())).is_err());
    }
}
