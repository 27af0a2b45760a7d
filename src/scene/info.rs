//! `glimpse info`: a fixed-layout, deterministic description of a loaded [`Scene`] (fixed float
//! precision, file order), so it can be read by a person and snapshotted.

use std::f32::consts::PI;
use std::fmt::Write;

use glam::Vec3;

use super::Scene;

/// Rec. 709 / sRGB luminance of linear RGB.
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Four decimals; `-0.0000` printed as `0.0000`.
fn num(x: f32) -> String {
    let s = format!("{:.4}", x);
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_owned(),
        _ => s,
    }
}

fn vec(v: Vec3) -> String {
    format!("({}, {}, {})", num(v.x), num(v.y), num(v.z))
}

/// The report printed by `glimpse info`.
pub fn describe(scene: &Scene) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let w = &mut out;
    let _ = writeln!(w, "scene       {}", scene.name);
    let _ = writeln!(w, "source      {}", scene.source);
    let _ = writeln!(
        w,
        "triangles   {} in {} objects, {} materials",
        scene.triangle_count(),
        scene.objects.len(),
        scene.materials.len()
    );

    let _ = writeln!(w, "\nobjects");
    let name_width = scene
        .objects
        .iter()
        .map(|o| o.name.chars().count())
        .chain([4])
        .max()
        .unwrap_or(4);
    let material_width = scene
        .objects
        .iter()
        .map(|o| scene.materials[o.material as usize].name.chars().count())
        .chain([8])
        .max()
        .unwrap_or(8);
    let index_width = scene
        .objects
        .len()
        .saturating_sub(1)
        .to_string()
        .len()
        .max(1);
    let _ = writeln!(
        w,
        "  {:>iw$}  {:<nw$}  {:>9}  {:<4}  {:<mw$}  {:>12}",
        "#",
        "name",
        "triangles",
        "kind",
        "material",
        "area",
        iw = index_width,
        nw = name_width,
        mw = material_width
    );
    for (i, object) in scene.objects.iter().enumerate() {
        let material = &scene.materials[object.material as usize];
        let mut kind = material.bsdf.kind().letter().to_string();
        if material.is_emitter() {
            kind.push('L');
        }
        let _ = writeln!(
            w,
            "  {:>iw$}  {:<nw$}  {:>9}  {:<4}  {:<mw$}  {:>12}",
            i,
            object.name,
            object.triangle_count,
            kind,
            material.name,
            num(object.area),
            iw = index_width,
            nw = name_width,
            mw = material_width
        );
    }

    let _ = writeln!(w, "\nlights");
    let emitters: Vec<_> = scene
        .objects
        .iter()
        .filter(|o| scene.materials[o.material as usize].is_emitter())
        .collect();
    let mut total_power = 0.0;
    let _ = writeln!(
        w,
        "  area emitters ({}), one-sided, Φ = π·L·A",
        emitters.len()
    );
    for object in &emitters {
        let radiance = scene.materials[object.material as usize].emission;
        let power = PI * radiance * object.area;
        total_power += luminance(power);
        let _ = writeln!(
            w,
            "    {}: L {}  A {}  Φ {} W  Y(Φ) {} W",
            object.name,
            vec(radiance),
            num(object.area),
            vec(power),
            num(luminance(power))
        );
    }
    let _ = writeln!(w, "  point lights ({}), Φ = 4π·I", scene.point_lights.len());
    for light in &scene.point_lights {
        let power = 4.0 * PI * light.intensity;
        total_power += luminance(power);
        let _ = writeln!(
            w,
            "    {}: position {}  I {} W/sr  Φ {} W  Y(Φ) {} W",
            light.name,
            vec(light.position),
            vec(light.intensity),
            vec(power),
            num(luminance(power))
        );
    }
    let _ = writeln!(w, "  total Y(Φ) {} W", num(total_power));

    let camera = &scene.camera;
    let to_world = camera.world_from_camera;
    let _ = writeln!(w, "\ncamera      {}", camera.name);
    let _ = writeln!(
        w,
        "  position  {}",
        vec(to_world.transform_point3(Vec3::ZERO))
    );
    let _ = writeln!(
        w,
        "  look      {}",
        vec(to_world.transform_vector3(Vec3::NEG_Z).normalize_or_zero())
    );
    let _ = writeln!(
        w,
        "  up        {}",
        vec(to_world.transform_vector3(Vec3::Y).normalize_or_zero())
    );
    let _ = writeln!(w, "  yfov      {}°", num(camera.yfov.to_degrees()));
    match camera.aspect_ratio {
        Some(aspect) => {
            let _ = writeln!(w, "  aspect    {}", num(aspect));
        }
        None => {
            let _ = writeln!(w, "  aspect    from the image size");
        }
    }

    let _ = writeln!(
        w,
        "\nbounds      min {}  max {}  diagonal {}",
        vec(scene.bounds_min),
        vec(scene.bounds_max),
        num(scene.diagonal())
    );
    match scene.default_resolution {
        Some((width, height)) => {
            let _ = writeln!(w, "resolution  {width} × {height} (from the file's extras)");
        }
        None => {
            let _ = writeln!(
                w,
                "resolution  not set by the scene (command line or its default)"
            );
        }
    }
    let _ = writeln!(
        w,
        "degenerate triangles skipped  {}",
        scene.report.degenerate_triangles
    );
    let _ = writeln!(w, "warnings ({})", scene.report.warnings.len());
    for warning in &scene.report.warnings {
        let _ = writeln!(w, "  - {warning}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_fixed_precision_and_no_negative_zero() {
        assert_eq!(num(1.0), "1.0000");
        assert_eq!(num(-0.0), "0.0000");
        assert_eq!(num(-0.00001), "0.0000");
        assert_eq!(num(-2.5), "-2.5000");
        assert!((luminance(Vec3::ONE) - 1.0).abs() < 1e-6);
    }
}
