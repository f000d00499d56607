//! The one vocabulary of colours the figures and the report page share: the motion
//! categories of a runs row, the marker colour of each transition kind, the categorical
//! palette and the greys of "no value". `report` hands these to the page in its
//! metadata, so a period doubling is the same colour in a PNG and on the page.

use crate::observe::transitions::Kind;

/// An sRGB colour.
pub type Rgb = (u8, u8, u8);

/// The motion states of a map, in legend order, with their colours.
pub const MOTION_CATEGORIES: [(&str, Rgb); 8] = [
    ("periodic 1T", (31, 119, 180)),
    ("periodic 2T", (44, 160, 44)),
    ("periodic 3T", (188, 189, 34)),
    ("periodic 4T+", (148, 103, 189)),
    ("quasi-periodic", (23, 190, 207)),
    ("chaotic", (214, 39, 40)),
    ("stopped", (40, 40, 40)),
    ("unresolved", (200, 200, 200)),
];

/// The index in [`MOTION_CATEGORIES`] of a row's motion and motion_n.
pub fn motion_category(motion: Option<&str>, n: f64) -> usize {
    match motion {
        Some("periodic") if n <= 1.0 => 0,
        Some("periodic") if n <= 2.0 => 1,
        Some("periodic") if n <= 3.0 => 2,
        Some("periodic") => 3,
        Some("quasi_periodic") => 4,
        Some("chaotic") => 5,
        Some("stopped") => 6,
        _ => 7,
    }
}

/// The marker colour of a transition kind: none of them a motion category's colour,
/// so a mark stands out over points coloured by motion.
pub fn kind_color(kind: Kind) -> Rgb {
    match kind {
        Kind::PeriodDoubling => (0, 0, 0),
        Kind::Fold => (255, 127, 14),
        Kind::NeimarkSacker => (227, 119, 194),
        Kind::ChaosOnset => (120, 0, 0),
        Kind::ChaosExit => (0, 90, 0),
        Kind::AttractorSwitch => (0, 60, 140),
        Kind::ModelChange => (110, 70, 0),
        Kind::Other => (127, 127, 127),
    }
}

/// Tableau-10 colours.
const PALETTE: [Rgb; 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// The i-th colour of the categorical palette (Tableau-10, repeating).
pub fn palette(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// Colours the palette cycles through before categories repeat (a basin map colours
/// this many attractors one by one).
pub const PALETTE_LEN: usize = PALETTE.len();

/// The category of what a palette cannot tell apart any more ("attractors 9 to 14").
pub const REST: Rgb = (200, 200, 200);
/// The category of rows without a value of their own (no record, no direction).
pub const NONE: Rgb = (40, 40, 40);
/// A row without a sweep direction on a hysteresis line.
pub const NO_DIRECTION: Rgb = (120, 120, 120);

/// The marker colour of a continuation's special point (the `special` column): a fold, a
/// period doubling and a Neimark–Sacker point in their transition kinds' colours.
pub fn special_color(special: &str) -> Rgb {
    match special {
        "fold" => kind_color(Kind::Fold),
        "period_doubling" => kind_color(Kind::PeriodDoubling),
        "neimark_sacker" => kind_color(Kind::NeimarkSacker),
        "branch_point" => (0, 60, 140),
        "grazing" => (110, 70, 0),
        _ => (127, 127, 127),
    }
}
