//! The live view (`--tev`): a local listener that decodes tev's IPC protocol stands in for tev.
//! An incremental run on a tiny scene creates one image with the composite's and the region
//! overlay's channels, updates the composite once per step (the last update is the final image,
//! bit for bit) and the overlay once per step; `pt` sends its final image last; a run with
//! nothing listening at the address completes with the same image; the images are the same
//! with and without the live view.

use std::{
    io::{ErrorKind, Read},
    net::TcpListener,
    path::Path,
    sync::{Arc, OnceLock},
    thread::JoinHandle,
    time::{Duration, Instant},
};

use glam::Vec3;
use glimpse::{
    model::{Method, PhotonSettings, Preset, PresetKind, RenderSettings},
    pipeline::{RenderJob, RenderOutcome, render},
    scene::{Scene, load::load_scene},
    systems::components::IncrementalSettings,
};

/// A decoded tev packet (the ones glimpse sends).
#[derive(Debug)]
enum Packet {
    Create {
        name: String,
        width: u32,
        height: u32,
        channels: Vec<String>,
    },
    Update {
        name: String,
        channels: Vec<String>,
        rect: [u32; 4],
        offsets: Vec<u64>,
        strides: Vec<u64>,
        data: Vec<f32>,
    },
    Other(u8),
}

/// Reads the fields of one packet body (after the length prefix).
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn take(&mut self, n: usize) -> &[u8] {
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        a
    }
    fn u8(&mut self) -> u8 {
        self.take(1)[0]
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take(4).try_into().unwrap())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take(8).try_into().unwrap())
    }
    fn string(&mut self) -> String {
        let end = self.0.iter().position(|&b| b == 0).expect("NUL-terminated");
        let s = String::from_utf8(self.take(end).to_vec()).unwrap();
        self.take(1);
        s
    }
}

fn decode(body: &[u8]) -> Packet {
    let mut f = Fields(body);
    match f.u8() {
        4 => {
            let _grab = f.u8();
            let name = f.string();
            let (width, height) = (f.u32(), f.u32());
            let n = f.u32();
            let channels = (0..n).map(|_| f.string()).collect();
            assert!(f.0.is_empty(), "trailing bytes in a create packet");
            Packet::Create {
                name,
                width,
                height,
                channels,
            }
        }
        6 => {
            let _grab = f.u8();
            let name = f.string();
            let n = f.u32() as usize;
            let channels = (0..n).map(|_| f.string()).collect();
            let rect = [f.u32(), f.u32(), f.u32(), f.u32()];
            let offsets = (0..n).map(|_| f.u64()).collect();
            let strides = (0..n).map(|_| f.u64()).collect();
            assert_eq!(f.0.len() % 4, 0, "the data is f32s");
            let data =
                f.0.chunks_exact(4)
                    .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                    .collect();
            Packet::Update {
                name,
                channels,
                rect,
                offsets,
                strides,
                data,
            }
        }
        t => Packet::Other(t),
    }
}

/// A stand-in for tev on 127.0.0.1: accepts one connection and decodes its packets until it
/// closes; gives up after a minute so a failing test cannot hang.
fn fake_tev() -> (String, JoinHandle<Vec<Packet>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    listener.set_nonblocking(true).unwrap();
    let handle = std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    assert!(Instant::now() < deadline, "nobody connected");
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => panic!("accept: {e}"),
            }
        };
        stream.set_nonblocking(false).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(60)))
            .unwrap();
        let mut bytes = Vec::new();
        stream
            .read_to_end(&mut bytes)
            .expect("the connection closes when the render ends");
        // Framing: a u32 length (counting itself), then the packet.
        let mut packets = Vec::new();
        let mut rest = &bytes[..];
        while !rest.is_empty() {
            let len = u32::from_le_bytes(rest[..4].try_into().unwrap()) as usize;
            assert!(len > 4 && len <= rest.len(), "bad packet length {len}");
            packets.push(decode(&rest[4..len]));
            rest = &rest[len..];
        }
        packets
    });
    (address, handle)
}

fn scene() -> Arc<Scene> {
    static SCENE: OnceLock<Arc<Scene>> = OnceLock::new();
    SCENE
        .get_or_init(|| {
            Arc::new(
                load_scene(
                    &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-bunny.gltf"),
                )
                .unwrap(),
            )
        })
        .clone()
}

/// The tiny incremental run of the stage snapshots (VB, 24×24, 4000 photons, max 16 spp).
fn incremental(tev: Option<String>) -> RenderOutcome {
    let scene = scene();
    let mut photons = PhotonSettings::for_scene(&scene, 0);
    photons.photons = 4000;
    photons.k = 40;
    let method = Method::Incremental(Preset {
        kind: PresetKind::Vb,
        adaptive: false,
    });
    let mut job = RenderJob::new(scene, 24, 24, RenderSettings::new(method, 1, 3));
    job.photons = Some(photons);
    let mut s = IncrementalSettings::for_preset(PresetKind::Vb);
    s.convergence.max_spp = 16;
    s.convergence.max_seconds = 1e9;
    job.incremental = Some(s);
    job.tev = tev;
    render(job).unwrap()
}

/// The run without a live view, once for all tests.
fn baseline() -> &'static [Vec3] {
    static IMAGE: OnceLock<Vec<Vec3>> = OnceLock::new();
    IMAGE.get_or_init(|| incremental(None).image)
}

fn bits(image: &[Vec3]) -> Vec<[u32; 3]> {
    image
        .iter()
        .map(|c| c.to_array().map(f32::to_bits))
        .collect()
}

/// An update's pixels as RGB (its channels interleaved, as glimpse sends them).
fn update_rgb(offsets: &[u64], strides: &[u64], data: &[f32]) -> Vec<Vec3> {
    assert_eq!(offsets, [0, 1, 2]);
    assert_eq!(strides, [3, 3, 3]);
    data.chunks_exact(3).map(Vec3::from_slice).collect()
}

#[test]
fn an_incremental_run_streams_every_step() {
    let (address, tev) = fake_tev();
    let outcome = incremental(Some(address));
    let packets = tev.join().expect("the fake tev decoded the stream");
    let name = "glimpse cornell-bunny vb";

    let creates: Vec<_> = packets
        .iter()
        .filter(|p| matches!(p, Packet::Create { .. }))
        .collect();
    assert_eq!(creates.len(), 1, "the image is created once");
    let Packet::Create {
        name: created,
        width,
        height,
        channels,
    } = creates[0]
    else {
        unreachable!()
    };
    assert!(matches!(packets[0], Packet::Create { .. }), "created first");
    assert_eq!(created, name);
    assert_eq!((*width, *height), (24, 24));
    assert_eq!(
        channels,
        &["R", "G", "B", "region.R", "region.G", "region.B"]
    );
    if let Some(Packet::Other(t)) = packets.iter().find(|p| matches!(p, Packet::Other(_))) {
        panic!("only create and update packets, got one of type {t}");
    }

    let mut composite = Vec::new();
    let mut region = Vec::new();
    for p in &packets {
        if let Packet::Update {
            name: n,
            channels,
            rect,
            offsets,
            strides,
            data,
        } = p
        {
            assert_eq!(n, name);
            assert_eq!(*rect, [0, 0, 24, 24], "the whole image in one packet");
            let rgb = update_rgb(offsets, strides, data);
            assert_eq!(rgb.len(), 24 * 24);
            if *channels == ["R", "G", "B"] {
                composite.push(rgb);
            } else if *channels == ["region.R", "region.G", "region.B"] {
                region.push(rgb);
            } else {
                panic!("unexpected channels {channels:?}");
            }
        }
    }
    let rendered = outcome.components.iter().filter(|c| c.3.is_some()).count();
    assert_eq!(
        rendered,
        outcome.components.len(),
        "every component rendered"
    );
    let steps = rendered + 1;
    assert_eq!(composite.len(), steps, "one composite update per step");
    assert_eq!(region.len(), steps, "one region overlay per step");
    assert_eq!(
        bits(composite.last().unwrap()),
        bits(&outcome.image),
        "the last update is the final image"
    );
    assert!(
        region
            .iter()
            .flatten()
            .all(|c| c.is_finite() && c.min_element() >= 0.0 && c.max_element() <= 1.0),
        "the overlay is a picture"
    );
    assert_eq!(
        bits(&outcome.image),
        bits(baseline()),
        "the live view changes the image"
    );
}

#[test]
fn a_run_with_nothing_listening_carries_on() {
    let address = {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().to_string()
    }; // dropped: nothing listens there now
    let outcome = incremental(Some(address));
    assert_eq!(bits(&outcome.image), bits(baseline()));
}

#[test]
fn pt_sends_its_final_image_last() {
    let (address, tev) = fake_tev();
    let mut job = RenderJob::in_memory(scene(), 16, 12, 4, 8, 1);
    job.tev = Some(address);
    let outcome = render(job).unwrap();
    let packets = tev.join().expect("the fake tev decoded the stream");
    let Packet::Create {
        name,
        width,
        height,
        channels,
    } = &packets[0]
    else {
        panic!("created first: {:?}", packets[0]);
    };
    assert_eq!(name, "glimpse cornell-bunny pt");
    assert_eq!((*width, *height), (16, 12));
    assert_eq!(channels, &["R", "G", "B"]);
    let updates: Vec<Vec<Vec3>> = packets[1..]
        .iter()
        .map(|p| match p {
            Packet::Update {
                channels,
                offsets,
                strides,
                data,
                ..
            } => {
                assert_eq!(channels, &["R", "G", "B"]);
                update_rgb(offsets, strides, data)
            }
            other => panic!("unexpected {other:?}"),
        })
        .collect();
    // The first pass is sent (then at most 10 a second), and the final image at the end.
    assert!(updates.len() >= 2);
    assert_eq!(bits(updates.last().unwrap()), bits(&outcome.image));
}
