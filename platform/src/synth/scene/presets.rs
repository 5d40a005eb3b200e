//! The built-in scene files (`slam synth --preset NAME`), compiled into the binary.

/// The built-in presets: name, one-line description, TOML text.
pub const PRESETS: [(&str, &str, &str); 5] = [
    (
        "room-static",
        "furnished 6 x 5 m room, smooth hand-held motion, nothing moves",
        include_str!("../../../presets/room-static.toml"),
    ),
    (
        "room-dynamic",
        "the furnished room with people walking across and two ceiling fans, TUM-VI-like loop",
        include_str!("../../../presets/room-dynamic.toml"),
    ),
    (
        "corridor-fast",
        "a long corridor walked quickly with fast rotations",
        include_str!("../../../presets/corridor-fast.toml"),
    ),
    (
        "room-walking",
        "the furnished room with a person walking across the view 1 m from a slow hand-held camera",
        include_str!("../../../presets/room-walking.toml"),
    ),
    (
        "room-loop",
        "the static room walked once around a closed 10 m loop in 56 s, looking at the walls (1800 frames)",
        include_str!("../../../presets/room-loop.toml"),
    ),
];

/// The TOML text of a preset.
pub fn preset_text(name: &str) -> Option<&'static str> {
    PRESETS
        .iter()
        .find(|(n, _, _)| n.eq_ignore_ascii_case(name))
        .map(|(_, _, t)| *t)
}

/// The names of the presets, comma separated, for messages.
pub fn preset_names() -> String {
    PRESETS.map(|(n, _, _)| n).join(", ")
}
