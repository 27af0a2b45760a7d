//! What each stage of the method produced, on a tiny fixed scene (cornell-bunny at 24×24, 4000
//! photons), as insta snapshots: the photon segmentation's region count and label hash per type
//! after connecting, merging, boundary refinement, rounding and at the end; the component table
//! with priorities in render order (VC's luminance, OM's DD05 against the finer pyramid); the
//! approximation's per-component values; the composite's per-component statistics after the
//! last blur. The run is stepped schedule by schedule ([`Pipeline`]) so the world can be read
//! between them.

mod common;

use std::fmt::Write;

use glimpse::{
    model::PresetKind,
    pipeline::Pipeline,
    systems::{
        components::{CompositeImage, LightComponent, Priority},
        mean_shift::SegmentationRecord,
    },
};

fn pipeline(kind: PresetKind) -> Pipeline {
    Pipeline::new(common::tiny_incremental_job(kind, kind == PresetKind::Vc)).unwrap()
}

/// `(id, type, pixels, priority)` of every component, highest priority first (ties: lower id,
/// the render order).
fn component_table(p: &mut Pipeline) -> Vec<(u32, usize, usize, f32)> {
    let mut q = p.world.query::<(&LightComponent, &Priority)>();
    let mut v: Vec<_> = q
        .iter(&p.world)
        .map(|(c, pr)| (c.id, c.def.lpt, c.def.pixels.len(), pr.0))
        .collect();
    v.sort_by(|a, b| b.3.total_cmp(&a.3).then(a.0.cmp(&b.0)));
    v
}

/// Mean of `values` over `pixels`.
fn mean_over(values: &[glam::Vec3], pixels: &[u32]) -> glam::Vec3 {
    pixels
        .iter()
        .map(|&i| values[i as usize])
        .sum::<glam::Vec3>()
        / pixels.len().max(1) as f32
}

#[test]
fn what_every_stage_produced() {
    let mut out = String::new();
    let mut vc = pipeline(PresetKind::Vc);
    vc.run_startup().unwrap();

    writeln!(
        out,
        "## photon segmentation (stage, type: regions, label hash)"
    )
    .unwrap();
    let record = vc.world.resource::<SegmentationRecord>().clone();
    for (stage, t, regions, hash) in &record.0 {
        writeln!(out, "{stage:10} type {t}: {regions:4} regions {hash:016x}").unwrap();
    }
    // Every type that has regions at the end went through every mean-shift stage, and its
    // regions never grow in number from merging on (rounding and refinement may split).
    let stages = ["connect", "merge", "boundaries", "round", "final"];
    for (_, t, _, _) in record.0.iter().filter(|r| r.0 == "final") {
        let seen: Vec<&str> = record.0.iter().filter(|r| r.1 == *t).map(|r| r.0).collect();
        assert_eq!(seen, stages, "type {t}");
    }

    writeln!(
        out,
        "\n## vc+ab components in priority order (id, type, pixels, priority)"
    )
    .unwrap();
    let table = component_table(&mut vc);
    for (id, t, n, p) in &table {
        writeln!(out, "{id:4} type {t} {n:4} px {p:.6e}").unwrap();
    }

    writeln!(out, "\n## vc+ab approximation per component (id: mean RGB)").unwrap();
    let defs: Vec<(u32, usize, Vec<u32>)> = {
        let mut q = vc.world.query::<&LightComponent>();
        let mut v: Vec<_> = q
            .iter(&vc.world)
            .map(|c| (c.id, c.def.lpt, c.def.pixels.clone()))
            .collect();
        v.sort_by_key(|c| c.0);
        v
    };
    {
        let composite = &vc.world.resource::<CompositeImage>().0;
        for (id, t, pixels) in &defs {
            let m = mean_over(&composite.approx[*t], pixels);
            writeln!(out, "{id:4} {:.6} {:.6} {:.6}", m.x, m.y, m.z).unwrap();
        }
    }

    while !vc.run_pass().unwrap() {}
    vc.run_finish().unwrap();
    writeln!(
        out,
        "\n## vc+ab composite after the last blur (id: mean RGB, mean variance)"
    )
    .unwrap();
    // Every rendered component's entity carries what it added, one value per pixel.
    {
        let mut q = vc.world.query::<(
            &LightComponent,
            &glimpse::method::incremental::ComponentSamples,
        )>();
        let with_samples: Vec<_> = q.iter(&vc.world).collect();
        assert_eq!(with_samples.len(), defs.len());
        for (c, s) in with_samples {
            assert_eq!(s.values.len(), c.def.pixels.len());
            assert_eq!(s.variance.len(), c.def.pixels.len());
        }
    }
    {
        let composite = &vc.world.resource::<CompositeImage>().0;
        assert!(composite.is_composed());
        for (id, t, pixels) in &defs {
            let m = mean_over(composite.composed(*t), pixels);
            let var = composite.rendered_variance(*t);
            let v = pixels
                .iter()
                .map(|&i| f64::from(var[i as usize]))
                .sum::<f64>()
                / pixels.len().max(1) as f64;
            writeln!(out, "{id:4} {:.6} {:.6} {:.6} {v:.4e}", m.x, m.y, m.z).unwrap();
        }
    }

    writeln!(
        out,
        "\n## om components in priority order (DD05 against the finer pyramid)"
    )
    .unwrap();
    let mut om = pipeline(PresetKind::Om);
    om.run_startup().unwrap();
    let table = component_table(&mut om);
    assert!(
        table.iter().any(|c| c.3 > 0.0),
        "DD05 gives some component a positive priority"
    );
    for (id, t, n, p) in &table {
        writeln!(out, "{id:4} type {t} {n:4} px {p:.6e}").unwrap();
    }

    insta::with_settings!({ snapshot_path => "../snapshots", prepend_module_to_snapshot => false }, {
        insta::assert_snapshot!("stage_outputs", out);
    });
}
