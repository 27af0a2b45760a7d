//! Photon shooting (docs/method.md, ShootPhotons): once, before rendering, when the run has [`PhotonSettings`].

use bevy_ecs::prelude::*;

use crate::{
    analysis::photon::{Photon, PhotonMap, PhotonParams, ShotPhotons},
    model::stages::PipelineSystems,
    model::{LptTypes, PhotonSettings, SceneData},
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        (shoot_photons, index_photons)
            .chain()
            .run_if(resource_exists::<PhotonSettings>)
            .in_set(PipelineSystems::ShootPhotons),
    );
}

/// The photon id of a [`Photon`] entity: its place in path order, which the `parent` indices
/// of the photons after it refer to.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct PhotonId(pub u32);

/// What the shooting counted, for the index: paths shot, escaped paths and their power,
/// whether the target was reached.
#[derive(Resource, Clone, Copy, Debug)]
pub struct PhotonShooting {
    pub paths: u64,
    pub escaped_paths: u64,
    pub escaped_power: glam::Vec3,
    pub complete: bool,
    pub target: usize,
}

/// Shoots the photons and spawns one [`Photon`] entity per stored hit (in one batch), each
/// with its [`PhotonId`]; the photons are the entities, the map is built from them by
/// [`index_photons`].
pub fn shoot_photons(
    mut commands: Commands,
    data: Res<SceneData>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
) {
    let ctx = data.photon_context(&lpt.0);
    let shot = ctx.shoot_photons(&PhotonParams::new(settings.photons, settings.seed));
    commands.insert_resource(PhotonShooting {
        paths: shot.paths,
        escaped_paths: shot.escaped_paths,
        escaped_power: shot.escaped_power,
        complete: shot.complete,
        target: settings.photons,
    });
    commands.spawn_batch(
        shot.photons
            .into_iter()
            .enumerate()
            .map(|(i, p)| (PhotonId(i as u32), p))
            .collect::<Vec<_>>(),
    );
}

/// Builds the [`PhotonMap`] — the flat arrays and the search tree every gather runs on — from
/// the photon entities, in photon id order.
pub fn index_photons(
    mut commands: Commands,
    shooting: Res<PhotonShooting>,
    photons: Query<(&PhotonId, &Photon)>,
) {
    let mut rows: Vec<(PhotonId, Photon)> = photons.iter().map(|(i, p)| (*i, *p)).collect();
    // Spawned in id order, so almost always sorted already (a linear pass).
    rows.sort_unstable_by_key(|r| r.0);
    let shot = ShotPhotons {
        photons: rows.into_iter().map(|r| r.1).collect(),
        paths: shooting.paths,
        escaped_paths: shooting.escaped_paths,
        escaped_power: shooting.escaped_power,
        complete: shooting.complete,
    };
    let map = PhotonMap::index(&shot);
    if !map.complete {
        tracing::warn!(
            "photon shooting stopped after {} paths with {} of {} D/G photons",
            map.paths,
            map.searchable.len(),
            shooting.target
        );
    }
    tracing::info!(
        "photons: {} paths, {} stored ({} D/G), {} escaped",
        map.paths,
        map.len(),
        map.searchable.len(),
        map.escaped_paths
    );
    commands.insert_resource(map);
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use bevy_ecs::system::RunSystemOnce;

    use super::*;
    use crate::analysis::lpt::LptSet;

    /// The system spawns one entity per row of the flat map, with the same contents.
    #[test]
    fn photon_entities_mirror_the_flat_map() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-egg.gltf");
        let scene = Arc::new(crate::scene::load::load_scene(&path).unwrap());
        let mut world = World::new();
        world.insert_resource(crate::pipeline::prepare_scene(scene.clone()));
        world.insert_resource(LptTypes(Arc::new(LptSet::thesis_default())));
        world.insert_resource(PhotonSettings {
            photons: 3000,
            ..PhotonSettings::for_scene(&scene, 2)
        });
        world.run_system_once(shoot_photons).unwrap();
        world.run_system_once(index_photons).unwrap();
        let map = world.resource::<PhotonMap>();
        assert_eq!(map.searchable.len(), 3000);
        let rows: Vec<Photon> = (0..map.len()).map(|i| map.photon(i)).collect();
        let mut q = world.query::<&Photon>();
        let mut entities: Vec<Photon> = q.iter(&world).copied().collect();
        assert_eq!(entities.len(), rows.len());
        // Entity order is not guaranteed: compare as multisets keyed by position bits.
        let key = |p: &Photon| (p.position.to_array().map(f32::to_bits), p.parent);
        entities.sort_by_key(key);
        let mut rows = rows;
        rows.sort_by_key(key);
        assert_eq!(entities, rows);
        // The index built from the entities is the map the shooting kernel builds directly.
        let direct = world
            .resource::<crate::model::SceneData>()
            .photon_context(&world.resource::<LptTypes>().0)
            .shoot(&PhotonParams::new(3000, 2));
        let map = world.resource::<PhotonMap>();
        assert_eq!(map.position, direct.position);
        assert_eq!(map.searchable, direct.searchable);
        assert_eq!(map.gather, direct.gather);
        assert_eq!(
            (map.paths, map.escaped_paths, map.complete),
            (direct.paths, direct.escaped_paths, direct.complete)
        );
    }
}
