//! The layout file: round trips, and every malformed line rejected with its
//! line number and reason.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::{Layout, LayoutErrorKind, ParseOptions, SiteKind};

#[test]
fn round_trip_is_exact() {
    for layout in [
        Layout::bench19(),
        Layout::hex(500, 22.4)
            .with_kind(&[10, 200, 333], SiteKind::Fiducial)
            .unwrap()
            .with_kind(&[7], SiteKind::Disabled)
            .unwrap(),
    ] {
        let text = layout.to_csv();
        assert!(text.starts_with("id,x_mm,y_mm,kind\n"));
        assert_eq!(Layout::from_csv(&text).unwrap(), layout);
    }
}

#[test]
fn columns_in_any_order_comments_and_spaces() {
    let text = "# bench subset\nkind, id, y_mm, x_mm\nrobot, 5, 0, 0\n# a fiducial\nfiducial, 9, 0, 22.4\n";
    let layout = Layout::from_csv(text).unwrap();
    assert_eq!(layout.sites.len(), 2);
    assert_eq!(layout.site(9).unwrap().kind, SiteKind::Fiducial);
    assert_eq!(layout.site(9).unwrap().pos.x, 22.4);
}

fn rejected(text: &str) -> (u64, LayoutErrorKind) {
    let e = Layout::from_csv(text).expect_err(text);
    // The message carries the line number for the user.
    assert!(
        e.to_string()
            .starts_with(&format!("layout line {}:", e.line)),
        "{e}"
    );
    (e.line, e.kind)
}

const HEADER: &str = "id,x_mm,y_mm,kind\n";

/// A malformed file, the line that must be blamed, and a check of the reason.
type Case = (String, u64, fn(&LayoutErrorKind) -> bool);

#[test]
fn malformed_lines_are_rejected_with_line_and_reason() {
    let ok = "1,0,0,robot\n";
    let cases: Vec<Case> = vec![
        (
            format!("{HEADER}{ok}2,NaN,0,robot\n"),
            3,
            |k| matches!(k, LayoutErrorKind::NotFinite { column, .. } if column == "x_mm"),
        ),
        (
            format!("{HEADER}{ok}2,30,inf,robot\n"),
            3,
            |k| matches!(k, LayoutErrorKind::NotFinite { column, .. } if column == "y_mm"),
        ),
        (
            format!("{HEADER}{ok}2,abc,0,robot\n"),
            3,
            |k| matches!(k, LayoutErrorKind::NotANumber { value, .. } if value == "abc"),
        ),
        (
            format!("{HEADER}{ok}2,30,,robot\n"),
            3,
            |k| matches!(k, LayoutErrorKind::NotANumber { column, .. } if column == "y_mm"),
        ),
        (format!("{HEADER}{ok}1,30,0,robot\n"), 3, |k| {
            matches!(
                k,
                LayoutErrorKind::DuplicateId {
                    id: 1,
                    first_line: 2
                }
            )
        }),
        (
            format!("{HEADER}{ok}2,30,0,camera\n"),
            3,
            |k| matches!(k, LayoutErrorKind::UnknownKind { value } if value == "camera"),
        ),
        (format!("{HEADER}{ok}2,19.9,0,robot\n"), 3, |k| {
            matches!(
                k,
                LayoutErrorKind::TooClose {
                    id: 2,
                    other_id: 1,
                    other_line: 2,
                    ..
                }
            )
        }),
        (format!("{HEADER}{ok}-4,30,0,robot\n"), 3, |k| {
            matches!(k, LayoutErrorKind::BadId { .. })
        }),
        (format!("{HEADER}{ok}2,30,0\n"), 3, |k| {
            matches!(
                k,
                LayoutErrorKind::FieldCount {
                    expected: 4,
                    found: 3
                }
            )
        }),
        (format!("{HEADER}{ok}2,30,0,robot,extra\n"), 3, |k| {
            matches!(k, LayoutErrorKind::FieldCount { found: 5, .. })
        }),
        (
            "id,x_mm,y_mm\n1,0,0\n".to_string(),
            1,
            |k| matches!(k, LayoutErrorKind::Header { problem, .. } if problem.contains("kind")),
        ),
        (
            "id,x_mm,y_mm,kind,z_mm\n".to_string(),
            1,
            |k| matches!(k, LayoutErrorKind::Header { problem, .. } if problem.contains("z_mm")),
        ),
        (
            "id,x_mm,x_mm,kind\n".to_string(),
            1,
            |k| matches!(k, LayoutErrorKind::Header { problem, .. } if problem.contains("repeated")),
        ),
        (String::new(), 1, |k| matches!(k, LayoutErrorKind::Empty)),
        (HEADER.to_string(), 2, |k| {
            matches!(k, LayoutErrorKind::NoSites)
        }),
    ];
    for (text, line, check) in cases {
        let (found_line, kind) = rejected(&text);
        assert_eq!(found_line, line, "{text:?}: {kind}");
        assert!(check(&kind), "{text:?}: {kind:?}");
    }
}

#[test]
fn too_close_is_found_far_down_a_large_file() {
    let mut layout = Layout::hex(5000, 22.4);
    let mut bad = layout.sites[10];
    bad.id = 99_999;
    bad.pos.x += 5.0;
    layout.sites.push(bad);
    let (line, kind) = rejected(&layout.to_csv());
    assert_eq!(line, 5002);
    assert!(
        matches!(
            kind,
            LayoutErrorKind::TooClose {
                id: 99_999,
                other_id: 11,
                ..
            }
        ),
        "{kind:?}"
    );
}

#[test]
fn minimum_spacing_is_an_option() {
    let text = format!("{HEADER}1,0,0,robot\n2,10,0,robot\n");
    assert!(Layout::from_csv(&text).is_err());
    let loose = ParseOptions {
        min_spacing_mm: 5.0,
    };
    assert_eq!(Layout::from_csv_with(&text, &loose).unwrap().sites.len(), 2);
}

#[test]
fn serde_json_round_trip() {
    let layout = Layout::bench19();
    let json = serde_json::to_string(&layout).unwrap();
    assert_eq!(serde_json::from_str::<Layout>(&json).unwrap(), layout);
}
