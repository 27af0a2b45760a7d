//! The blurs the Blur stage composes with (`--blur`, thesis §6.4.2, §8.2.1): how the
//! approximated pixels of a layer are blurred against the rendered ones. One blur is one file
//! here with its kernel and one line in [`blurs`]; a test fails when a [`BlurMode`] has no line.

mod masked;
mod none;
mod seam_free;

use crate::method::incremental::{BlurFn, BlurMode};

/// Every blur, one line each.
pub fn blurs() -> Vec<(BlurMode, BlurFn)> {
    vec![
        (BlurMode::None, none::blur),
        (BlurMode::Masked, masked::blur),
        (BlurMode::SeamFree, seam_free::blur),
    ]
}

/// The kernel of `mode`.
pub fn blur_fn(mode: BlurMode) -> BlurFn {
    blurs()
        .into_iter()
        .find(|(m, _)| *m == mode)
        .map(|(_, f)| f)
        .unwrap_or_else(|| {
            panic!(
                "--blur {} has no kernel: add a line in systems::blurs::blurs",
                mode.name()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// Every `--blur` value has exactly one kernel.
    #[test]
    fn every_blur_mode_has_one_kernel() {
        let registered: Vec<BlurMode> = blurs().iter().map(|b| b.0).collect();
        for mode in BlurMode::value_variants() {
            assert_eq!(
                registered.iter().filter(|m| *m == mode).count(),
                1,
                "{mode:?} needs exactly one line in blurs::blurs()"
            );
        }
    }
}
