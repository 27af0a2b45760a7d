//! DD05's priority (§3.6.2): the variance of a component's estimate against a finer
//! segmentation of its type.

use bevy_ecs::prelude::*;

use crate::{
    method::component::priority_dd05,
    systems::components::{EstimateLayers, FinerLabels, LightComponent, Priority},
};

/// DD05's priority against the finer segmentation (§3.6.2).
pub fn prioritise_dd05(
    finer: Res<FinerLabels>,
    layers: Res<EstimateLayers>,
    mut components: Query<(&LightComponent, &mut Priority)>,
) {
    for (c, mut p) in components.iter_mut() {
        p.0 = priority_dd05(&c.def, &layers.0[c.def.lpt], &finer.0[c.def.lpt]);
    }
}
