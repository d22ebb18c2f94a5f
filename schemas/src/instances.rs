//! Several streams of one kind in a session: a rig of several boards records each board's
//! `raw_serial`, `board_readings`, `cell_frames`, `synced_frames` and `clock_estimates` as
//! a stream of its own, with the kind's schema (its metadata still names the kind).
//!
//! The first board's streams keep the kind's name, so a one-board session is what it was;
//! board `N` (counted from 0) of a larger rig records `KIND.boardN`.

/// The name of `kind`'s stream for board `board` of the rig (0 is the first): `kind` itself
/// for the first board, `kind.boardN` for the others.
pub fn board_stream(kind: &str, board: usize) -> String {
    if board == 0 { kind.to_string() } else { format!("{kind}.board{board}") }
}

/// Whether `name` is a stream of kind `kind`: the kind's own name, or `kind.SUFFIX` with a
/// suffix of lowercase ASCII letters, digits and `_` (so it is also a safe folder name).
pub fn is_stream_of(name: &str, kind: &str) -> bool {
    match name.strip_prefix(kind) {
        Some("") => true,
        Some(rest) => rest.strip_prefix('.').is_some_and(|s| {
            !s.is_empty() && s.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
        }),
        None => false,
    }
}

/// The board a stream of kind `kind` belongs to, by [`board_stream`]'s naming: `None` if
/// `name` is not a per-board stream of that kind.
pub fn board_of(name: &str, kind: &str) -> Option<usize> {
    match name.strip_prefix(kind)? {
        "" => Some(0),
        rest => rest.strip_prefix(".board")?.parse().ok().filter(|&b: &usize| b > 0 && board_stream(kind, b) == name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_board_keeps_the_kind_and_the_others_are_numbered() {
        assert_eq!(board_stream("raw_serial", 0), "raw_serial");
        assert_eq!(board_stream("raw_serial", 3), "raw_serial.board3");
        for b in 0..12 {
            assert_eq!(board_of(&board_stream("cell_frames", b), "cell_frames"), Some(b));
        }
    }

    #[test]
    fn names_of_other_kinds_or_unsafe_suffixes_are_not_the_kinds() {
        assert!(is_stream_of("board_readings", "board_readings"));
        assert!(is_stream_of("board_readings.board2", "board_readings"));
        assert!(!is_stream_of("board_readings2", "board_readings"));
        assert!(!is_stream_of("board_readings.", "board_readings"));
        assert!(!is_stream_of("board_readings./x", "board_readings"));
        assert!(!is_stream_of("board_readings.B", "board_readings"));
        assert!(!is_stream_of("raw_serial", "board_readings"));
        assert_eq!(board_of("raw_serial.board0", "raw_serial"), None);
        assert_eq!(board_of("raw_serial.board01", "raw_serial"), None);
        assert_eq!(board_of("raw_serial.left", "raw_serial"), None);
        assert_eq!(board_of("raw_serials", "raw_serial"), None);
    }
}
