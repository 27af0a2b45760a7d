//! Every choice the command line offers has its systems registered: a `--segment` value
//! without a line in `systems::segmenters::segmenters()` would leave the photon segmentation
//! undone (the run stops with an error), a `--priority` value without a heuristic every
//! priority at 0 (checked in `systems::priorities`' own test).

use clap::ValueEnum;
use glimpse::{cli::SegmentKind, systems::segmenters::segmenters};

#[test]
fn every_segment_value_has_its_systems() {
    let registered: Vec<&str> = segmenters().iter().map(|s| s.name).collect();
    for kind in SegmentKind::value_variants() {
        let name = kind
            .to_possible_value()
            .expect("a named value")
            .get_name()
            .to_string();
        assert_eq!(
            registered.iter().filter(|r| **r == name).count(),
            1,
            "--segment {name} needs exactly one line in systems::segmenters::segmenters()"
        );
    }
}
