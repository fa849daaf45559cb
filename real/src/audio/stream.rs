//! The emulated controller's sound card, over TCP: what its simulated microphones hear, as the
//! real backend would hear a USB card, in real time. There is no standard for this, so the wire
//! is aurl's own and minimal: one header line, `aurl-sound-card 1 RATE NAME,NAME,...`, then
//! blocks of a big-endian u64 (the first sample's index on the controller's sample clock: sample
//! n was recorded at n / RATE s of controller time), a big-endian u32 frame count and the frames
//! as interleaved little-endian f32. A block leaves once all of it has been "recorded".

use super::{AudioBlock, AudioError, AudioSource, Stamp};
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

const MAGIC: &str = "aurl-sound-card 1";
/// Frames per block: 10 ms at 44.1 kHz, as a USB card's period.
pub const BLOCK_FRAMES: usize = 441;
/// The most frames a block may say it holds: a malformed count is refused, not allocated.
const MAX_BLOCK_FRAMES: u32 = 1 << 16;
/// The most channels a header may name: a malformed header allocates nothing large.
const MAX_CHANNELS: usize = 64;

/// Serves one client from now until it leaves: `content(first, frames)` gives the interleaved
/// samples of `frames` frames from sample index `first`, or `None` to close the link.
pub fn serve_sound_card(
    mut stream: TcpStream,
    rate: u32,
    names: &[String],
    epoch: Instant,
    mut content: impl FnMut(u64, usize) -> Option<Vec<f32>>,
) -> std::io::Result<()> {
    stream.set_nodelay(true)?;
    writeln!(stream, "{MAGIC} {rate} {}", names.join(","))?;
    let rate_f = f64::from(rate);
    let mut next = (epoch.elapsed().as_secs_f64() * rate_f) as u64;
    loop {
        let end = next + BLOCK_FRAMES as u64;
        let due = epoch + Duration::from_secs_f64(end as f64 / rate_f);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let Some(samples) = content(next, BLOCK_FRAMES) else {
            return Ok(());
        };
        let mut bytes = Vec::with_capacity(12 + samples.len() * 4);
        bytes.extend_from_slice(&next.to_be_bytes());
        bytes.extend_from_slice(&(BLOCK_FRAMES as u32).to_be_bytes());
        for x in samples {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        match stream.write_all(&bytes) {
            Ok(()) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::BrokenPipe
                        | ErrorKind::ConnectionReset
                        | ErrorKind::ConnectionAborted
                ) =>
            {
                return Ok(());
            }
            Err(e) => return Err(e),
        }
        next = end;
    }
}

/// The client's side: the twin's sound card as an [`AudioSource`].
pub struct StreamSource {
    reader: BufReader<TcpStream>,
    address: SocketAddr,
    rate: u32,
    names: Vec<String>,
}

impl StreamSource {
    pub fn connect(address: SocketAddr, timeout: Duration) -> Result<StreamSource, AudioError> {
        let device = || format!("twin sound card {address}");
        let stream =
            TcpStream::connect_timeout(&address, timeout).map_err(|e| AudioError::Device {
                device: device(),
                detail: e.to_string(),
            })?;
        stream.set_read_timeout(Some(timeout))?;
        let mut reader = BufReader::new(stream);
        let mut header = String::new();
        (&mut reader).take(4096).read_line(&mut header)?;
        let malformed = || AudioError::Malformed(format!("header {:?}", header.trim_end()));
        let rest = header
            .trim_end()
            .strip_prefix(MAGIC)
            .and_then(|r| r.strip_prefix(' '))
            .ok_or_else(malformed)?;
        let (rate, names) = rest.split_once(' ').ok_or_else(malformed)?;
        let rate: u32 = rate.parse().ok().filter(|&r| r > 0).ok_or_else(malformed)?;
        let names: Vec<String> = names.split(',').map(str::to_string).collect();
        if names.iter().any(String::is_empty) || names.len() > MAX_CHANNELS {
            return Err(malformed());
        }
        Ok(StreamSource {
            reader,
            address,
            rate,
            names,
        })
    }
}

impl AudioSource for StreamSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn channel_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn describe(&self) -> String {
        format!("twin {}", self.address)
    }

    fn next_block(&mut self, timeout: Duration) -> Result<Option<AudioBlock>, AudioError> {
        self.reader.get_ref().set_read_timeout(Some(timeout))?;
        let mut head = [0u8; 12];
        match self.reader.read_exact(&mut head[..1]) {
            Ok(()) => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return Ok(None);
            }
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => {
                return Err(AudioError::Stopped("the twin closed its sound card".into()));
            }
            Err(e) => return Err(e.into()),
        }
        // A block once begun is read whole, however long it takes.
        self.reader
            .get_ref()
            .set_read_timeout(Some(Duration::from_secs(5)))?;
        self.reader.read_exact(&mut head[1..])?;
        let first = u64::from_be_bytes(head[..8].try_into().expect("8 bytes"));
        let frames = u32::from_be_bytes(head[8..].try_into().expect("4 bytes"));
        if frames == 0 || frames > MAX_BLOCK_FRAMES {
            return Err(AudioError::Malformed(format!(
                "a block of {frames} frames (1 ... {MAX_BLOCK_FRAMES})"
            )));
        }
        let mut bytes = vec![0u8; frames as usize * self.names.len() * 4];
        self.reader.read_exact(&mut bytes)?;
        let samples = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
            .collect();
        Ok(Some(AudioBlock {
            start: Stamp::Controller(first as f64 / f64::from(self.rate)),
            samples,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    /// Blocks arrive in order, stamped on the sample clock, with what the content said.
    #[test]
    fn blocks_carry_their_place_on_the_sample_clock() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap();
        let epoch = Instant::now();
        std::thread::spawn(move || {
            let (s, _) = listener.accept().unwrap();
            let names = vec!["left".to_string(), "right".to_string()];
            let _ = serve_sound_card(s, 44_100, &names, epoch, |first, frames| {
                Some(
                    (0..frames)
                        .flat_map(|k| [(first + k as u64) as f32, -((first + k as u64) as f32)])
                        .collect(),
                )
            });
        });
        let mut source = StreamSource::connect(address, Duration::from_secs(2)).unwrap();
        assert_eq!(source.sample_rate(), 44_100);
        assert_eq!(source.channel_names(), ["left", "right"]);
        let a = source.next_block(Duration::from_secs(1)).unwrap().unwrap();
        let b = source.next_block(Duration::from_secs(1)).unwrap().unwrap();
        let (Stamp::Controller(ta), Stamp::Controller(tb)) = (a.start, b.start) else {
            panic!("controller stamps");
        };
        assert!((tb - ta - BLOCK_FRAMES as f64 / 44_100.0).abs() < 1e-9);
        assert_eq!(a.samples[0], (ta * 44_100.0).round() as f32);
        assert_eq!(a.samples[1], -a.samples[0]);
        assert_eq!(a.samples.len(), 2 * BLOCK_FRAMES);
    }

    #[test]
    fn a_malformed_header_or_block_is_refused_by_what_is_wrong() {
        for (wire, why) in [
            (b"hello\n".to_vec(), "header"),
            (
                {
                    let mut w = b"aurl-sound-card 1 44100 a\n".to_vec();
                    w.extend_from_slice(&0u64.to_be_bytes());
                    w.extend_from_slice(&u32::MAX.to_be_bytes());
                    w
                },
                "frames",
            ),
        ] {
            let listener = TcpListener::bind("127.0.0.1:0").unwrap();
            let address = listener.local_addr().unwrap();
            std::thread::spawn(move || {
                let (mut s, _) = listener.accept().unwrap();
                s.write_all(&wire).unwrap();
                std::thread::sleep(Duration::from_millis(200));
            });
            let err = StreamSource::connect(address, Duration::from_secs(2))
                .and_then(|mut s| s.next_block(Duration::from_secs(1)))
                .unwrap_err();
            assert!(err.to_string().contains(why), "{err}");
        }
    }
}
