//! Energy per predicted second (§8.2.3): the cost of a component predicted from the components
//! rendered so far.

use bevy_ecs::prelude::*;

use crate::systems::components::{Costs, IncrementalSettings, LightComponent, Priority, Rendered};

/// Energy per predicted second (§8.2.3), re-run before every step as the model learns.
pub fn prioritise_per_second(
    costs: Res<Costs>,
    settings: Res<IncrementalSettings>,
    mut components: Query<(&LightComponent, &mut Priority), Without<Rendered>>,
) {
    let spp = f64::from(settings.convergence.min_spp.max(16));
    for (c, mut p) in components.iter_mut() {
        p.0 = costs.0.priority(&c.def, spp);
    }
}
