//! Photon shooting (SPEC §3): once, before rendering, when the run has [`PhotonSettings`].

use bevy_ecs::prelude::*;

use crate::{
    components::{LptTypes, PhotonSettings, SceneData},
    photon::{PhotonContext, PhotonParams},
    pipeline::PipelineSystems,
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        shoot_photons
            .run_if(resource_exists::<PhotonSettings>)
            .in_set(PipelineSystems::ShootPhotons),
    );
}

/// Shoots the photons, spawns one [`Photon`](crate::photon::Photon) entity per stored hit (in
/// one batch) and inserts the flat [`PhotonMap`](crate::photon::PhotonMap) resource.
pub fn shoot_photons(
    mut commands: Commands,
    data: Res<SceneData>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
) {
    let ctx = PhotonContext {
        scene: &data.scene,
        accel: &data.accel,
        lights: &data.lights,
        lpt: &lpt.0,
    };
    let map = ctx.shoot(&PhotonParams::new(settings.photons, settings.seed));
    if !map.complete {
        tracing::warn!(
            "photon shooting stopped after {} paths with {} of {} D/G photons",
            map.paths,
            map.searchable.len(),
            settings.photons
        );
    }
    tracing::info!(
        "photons: {} paths, {} stored ({} D/G), {} escaped",
        map.paths,
        map.len(),
        map.searchable.len(),
        map.escaped_paths
    );
    commands.spawn_batch((0..map.len()).map(|i| map.photon(i)).collect::<Vec<_>>());
    commands.insert_resource(map);
}
