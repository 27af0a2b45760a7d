//! Mean luminance of the approximation (§6.4.1).

use bevy_ecs::prelude::*;

use crate::{
    method::component::priority_mean_luminance,
    systems::components::{LightComponent, Priority},
};

/// Each component's priority is the mean luminance of its approximation.
pub fn prioritise_luminance(mut components: Query<(&LightComponent, &mut Priority)>) {
    for (c, mut p) in components.iter_mut() {
        p.0 = priority_mean_luminance(&c.def);
    }
}
