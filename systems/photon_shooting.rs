//! Photon shooting (SPEC §3): once, before rendering, when the run has [`PhotonSettings`].

use bevy_ecs::prelude::*;

use crate::{
    analysis::photon::PhotonParams,
    model::stages::PipelineSystems,
    model::{LptTypes, PhotonSettings, SceneData},
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        shoot_photons
            .run_if(resource_exists::<PhotonSettings>)
            .in_set(PipelineSystems::ShootPhotons),
    );
}

/// Shoots the photons, spawns one [`Photon`](crate::analysis::photon::Photon) entity per stored hit (in
/// one batch) and inserts the flat [`PhotonMap`](crate::analysis::photon::PhotonMap) resource.
pub fn shoot_photons(
    mut commands: Commands,
    data: Res<SceneData>,
    lpt: Res<LptTypes>,
    settings: Res<PhotonSettings>,
) {
    let ctx = data.photon_context(&lpt.0);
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

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use bevy_ecs::system::RunSystemOnce;

    use super::*;
    use crate::{analysis::lpt::LptSet, analysis::photon::Photon, analysis::photon::PhotonMap};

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
    }
}
