//! The live view (the Output stage, `--tev`): every intermediate image streamed to the tev HDR
//! viewer over its IPC protocol ([`tev_client`]), as pbrt-v4's `--display-server` does.
//!
//! One image `glimpse <scene> <method>` is created in tev at the first update and updated in
//! place. The incremental methods send the composite's `R,G,B` after every step (step 0, the
//! approximation, then each component) and, beside it, the channel group `region.R/G/B`: the
//! region just rendered as `<stem>.<step:04>.region.png` pictures it (the image dimmed, the
//! component at full brightness and outlined, through the run's `--exposure` and `--tone-map`;
//! see [`region_highlight`](crate::evaluation::pictures::region_highlight)), in linear values.
//! `pt` sends the current mean image after a pass at most every [`PT_INTERVAL`], and the final
//! image at the end.
//!
//! The live view only reads (the images written are the same with and without it), and its
//! time is left out of the render's ([`Progress::excluded`]). When nothing listens at the
//! address, or the connection drops, it says so once and the render carries on without it.

use std::{
    net::{TcpStream, ToSocketAddrs},
    time::{Duration, Instant},
};

use bevy_ecs::prelude::*;
use glam::Vec3;
use tev_client::{PacketCreateImage, PacketUpdateImage, TevClient};

use crate::{
    model::stages::PipelineSystems,
    model::{Film, Pixel, Progress},
    render::integrator::SampleStats,
    systems::{
        components::{CompositeImage, LastStep, LightComponent, Rendered, incremental},
        composite::FinalImage,
        path_tracing::method_is_pt,
        pixels::gather,
    },
};

/// tev's default IPC address (`--tev` without a value).
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:14158";
/// The shortest time between two of `pt`'s updates (at most 10 a second).
pub const PT_INTERVAL: Duration = Duration::from_millis(100);
/// How long connecting may take before the render carries on without the live view.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// How long one packet may take to send before the connection counts as dropped.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// Floats per update packet at most: larger images are sent in strips of rows.
const MAX_PACKET_FLOATS: usize = 1 << 20;

/// The composite's channels.
pub const RGB_CHANNELS: [&str; 3] = ["R", "G", "B"];
/// The incremental methods' region overlay.
pub const REGION_CHANNELS: [&str; 3] = ["region.R", "region.G", "region.B"];

/// The connection to tev, opened at the first update.
#[derive(Resource, Debug)]
pub struct LiveView {
    address: String,
    /// The image's name in tev: `glimpse <scene> <method>`.
    name: String,
    /// With the `region.*` channel group.
    overlay: bool,
    client: Option<TevClient>,
    /// Whether connecting was tried (it is tried once).
    tried: bool,
    /// When `pt` last sent an update.
    last_update: Option<Instant>,
}

impl LiveView {
    pub fn new(address: &str, scene: &str, method: &str, overlay: bool) -> Self {
        Self {
            address: address.to_string(),
            name: format!("glimpse {scene} {method}"),
            overlay,
            client: None,
            tried: false,
            last_update: None,
        }
    }

    /// The image's name in tev.
    pub fn image_name(&self) -> &str {
        &self.name
    }

    /// Whether the live view is (still) connected.
    pub fn connected(&self) -> bool {
        self.client.is_some()
    }

    /// The channels of the image: `R,G,B`, then the overlay's.
    fn channels(&self) -> Vec<&'static str> {
        let mut c = RGB_CHANNELS.to_vec();
        if self.overlay {
            c.extend(REGION_CHANNELS);
        }
        c
    }

    /// Connects (once) and creates the image; `false` when there is no connection.
    fn ensure_connected(&mut self, width: u32, height: u32) -> bool {
        if self.tried {
            return self.client.is_some();
        }
        self.tried = true;
        let stream = connect(&self.address).and_then(|s| {
            s.set_write_timeout(Some(WRITE_TIMEOUT))?;
            s.set_nodelay(true)?;
            Ok(s)
        });
        let mut client = match stream {
            Ok(s) => TevClient::wrap(s),
            Err(e) => {
                tracing::warn!(
                    "--tev: no tev at {} ({e}); the render carries on without the live view",
                    self.address
                );
                return false;
            }
        };
        let channels = self.channels();
        let created = client.send(PacketCreateImage {
            image_name: &self.name,
            grab_focus: true,
            width,
            height,
            channel_names: &channels,
        });
        match created {
            Ok(()) => {
                self.client = Some(client);
                true
            }
            Err(e) => {
                self.dropped(&e);
                false
            }
        }
    }

    fn dropped(&mut self, e: &std::io::Error) {
        tracing::warn!(
            "--tev: the connection to tev at {} dropped ({e}); the render carries on without the live view",
            self.address
        );
        self.client = None;
    }

    /// Sends `rgb` (row-major, `width × height`) as the channels `names`, in strips of rows of
    /// at most [`MAX_PACKET_FLOATS`] floats.
    fn update(&mut self, width: u32, height: u32, names: &[&str; 3], rgb: &[Vec3]) {
        if rgb.is_empty() || !self.ensure_connected(width, height) {
            return;
        }
        let w = width as usize;
        let rows = (MAX_PACKET_FLOATS / (3 * w)).max(1);
        let mut result = Ok(());
        for (strip, pixels) in rgb.chunks(rows * w).enumerate() {
            let data: Vec<f32> = pixels.iter().flat_map(|c| c.to_array()).collect();
            let client = self.client.as_mut().expect("connected");
            result = client.send(PacketUpdateImage {
                image_name: &self.name,
                grab_focus: false,
                channel_names: names,
                channel_offsets: &[0, 1, 2],
                channel_strides: &[3, 3, 3],
                x: 0,
                y: (strip * rows) as u32,
                width,
                height: (pixels.len() / w) as u32,
                data: &data,
            });
            if result.is_err() {
                break;
            }
        }
        if let Err(e) = result {
            self.dropped(&e);
        }
    }
}

/// A TCP connection to `address` (`HOST:PORT`), trying each address it resolves to for at most
/// [`CONNECT_TIMEOUT`].
fn connect(address: &str) -> std::io::Result<TcpStream> {
    let mut last = None;
    for a in address.to_socket_addrs()? {
        match TcpStream::connect_timeout(&a, CONNECT_TIMEOUT) {
            Ok(s) => return Ok(s),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::NotFound, "no address to connect to")
    }))
}

/// Startup: step 0 (the approximation) of the incremental methods.
pub fn add_startup_systems(startup: &mut Schedule) {
    startup.add_systems(
        stream_step
            .run_if(incremental)
            .in_set(PipelineSystems::Output),
    );
}

/// Every pass: the step just rendered, or `pt`'s current mean image (throttled).
pub fn add_pass_systems(pass: &mut Schedule) {
    pass.add_systems(
        (
            stream_step.run_if(incremental),
            stream_pass.run_if(method_is_pt),
        )
            .in_set(PipelineSystems::Output),
    );
}

/// The end: `pt`'s final image (with the light-traced part, if any).
pub fn add_finish_systems(finish: &mut Schedule) {
    finish.add_systems(
        stream_final
            .run_if(method_is_pt)
            .in_set(PipelineSystems::Output),
    );
}

/// Leaves the live view's time out of the render's.
fn exclude(progress: Option<&mut Progress>, t0: Instant) {
    if let Some(p) = progress {
        p.excluded += t0.elapsed();
    }
}

/// Sends the composite after every step, and the region just rendered (none at step 0).
pub fn stream_step(
    film: Res<Film>,
    composite: Res<CompositeImage>,
    last: Res<LastStep>,
    rendered: Query<(&LightComponent, &Rendered)>,
    mut progress: Option<ResMut<Progress>>,
    (mut live, plan): (ResMut<LiveView>, Res<crate::model::OutputPlan>),
) {
    if last.0.is_none() || (live.tried && !live.connected()) {
        return; // nothing rendered this pass, or no tev
    }
    let t0 = Instant::now();
    let _s = tracing::info_span!("live_view", stage = "Output").entered();
    let (w, h) = (film.width, film.height);
    let step = progress.as_ref().map_or(0, |p| p.pass);
    let (rgb, _) = composite.0.image();
    live.update(w, h, &RGB_CHANNELS, &rgb);
    if live.overlay && live.connected() {
        let region = rendered
            .iter()
            .find(|(_, r)| r.step == step && step > 0)
            .map_or(&[][..], |(c, _)| &c.def.pixels[..]);
        let pic = crate::evaluation::pictures::region_highlight(
            &rgb,
            w as usize,
            h as usize,
            region,
            &plan.display,
        );
        live.update(w, h, &REGION_CHANNELS, &picture_linear(&pic.bytes));
    }
    exclude(progress.as_deref_mut(), t0);
}

/// `pt`: the current mean image after a pass, at most every [`PT_INTERVAL`].
pub fn stream_pass(
    film: Res<Film>,
    mut progress: ResMut<Progress>,
    pixels: Query<(&Pixel, &SampleStats)>,
    mut live: ResMut<LiveView>,
) {
    if (live.tried && !live.connected())
        || live.last_update.is_some_and(|t| t.elapsed() < PT_INTERVAL)
    {
        return;
    }
    let t0 = Instant::now();
    let _s = tracing::info_span!("live_view", stage = "Output").entered();
    let stats = gather(&film, pixels.iter().map(|(p, s)| (*p, *s)));
    let rgb: Vec<Vec3> = stats.iter().map(SampleStats::mean).collect();
    live.update(film.width, film.height, &RGB_CHANNELS, &rgb);
    live.last_update = Some(Instant::now());
    exclude(Some(&mut progress), t0);
}

/// `pt`: the final image, as the run returns it.
pub fn stream_final(
    film: Res<Film>,
    final_image: Option<Res<FinalImage>>,
    mut live: ResMut<LiveView>,
) {
    let Some(f) = final_image else { return };
    live.update(film.width, film.height, &RGB_CHANNELS, &f.image);
}

/// An 8-bit sRGB picture (RGB bytes) in linear values, as tev expects.
fn picture_linear(bytes: &[u8]) -> Vec<Vec3> {
    let lut: Vec<f32> = (0..=255u8)
        .map(|b| {
            let c = b as f32 / 255.0;
            if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            }
        })
        .collect();
    bytes
        .chunks_exact(3)
        .map(|p| Vec3::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]))
        .collect()
}
