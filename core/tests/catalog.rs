//! Catalog files: what they accept, every bad row named by line, and the
//! drop report of a projection.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::targets::{CatalogErrorKind as K, catalog::CatalogReport};
use csa_core::{Catalog, Configuration, Field, FocalPlane, ReachOptions};

#[test]
fn reads_optional_columns_in_any_order() {
    let text = "# eBOSS-like\ndec,ra,magnitude,id,priority\n2.0,150.0,21.3,7,2\n2.01,150.02,,8,1\n";
    let c = Catalog::from_csv(text).unwrap();
    assert_eq!(c.entries.len(), 2);
    assert_eq!(c.entries[0].id, 7);
    assert_eq!(c.entries[0].priority, 2.0);
    assert_eq!(c.entries[0].magnitude, Some(21.3));
    assert_eq!(c.entries[1].magnitude, None);
    // Without an id column, the line number is the id.
    let c = Catalog::from_csv("ra,dec\n10,20\n11,20\n").unwrap();
    assert_eq!(
        c.entries.iter().map(|e| e.id).collect::<Vec<_>>(),
        vec![2, 3]
    );
    assert_eq!(c.entries[0].priority, 1.0);
}

/// A bad catalog, the line to blame, and a check of the reason.
type Case = (&'static str, u64, fn(&K) -> bool);

#[test]
fn every_bad_row_is_named_by_line() {
    let cases: Vec<Case> = vec![
        (
            "ra,dec\n10,20\n11,\n",
            3,
            |k| matches!(k, K::Missing(c) if c == "dec"),
        ),
        (
            "ra,dec\n10,20\nabc,20\n",
            3,
            |k| matches!(k, K::NotANumber { column, .. } if column == "ra"),
        ),
        (
            "ra,dec\n10,NaN\n",
            2,
            |k| matches!(k, K::NotFinite { column, .. } if column == "dec"),
        ),
        (
            "ra,dec\n10,20\n10,91\n",
            3,
            |k| matches!(k, K::DecOutOfRange(v) if *v == 91.0),
        ),
        ("ra,dec\n10,-90.5\n", 2, |k| {
            matches!(k, K::DecOutOfRange(_))
        }),
        ("ra,dec\n-1,0\n", 2, |k| matches!(k, K::RaOutOfRange(_))),
        ("ra,dec,priority\n1,0,-2\n", 2, |k| {
            matches!(k, K::NegativePriority(_))
        }),
        ("ra,dec,id\n1,0,5\n2,0,5\n", 3, |k| {
            matches!(
                k,
                K::DuplicateId {
                    id: 5,
                    first_line: 2
                }
            )
        }),
        ("ra,dec,id\n1,0,x\n", 2, |k| matches!(k, K::BadId(_))),
        ("ra,dec\n1,0,3\n", 2, |k| {
            matches!(
                k,
                K::FieldCount {
                    expected: 2,
                    found: 3
                }
            )
        }),
        (
            "ra,dec,colour\n1,0,red\n",
            1,
            |k| matches!(k, K::Header(h) if h.contains("colour")),
        ),
        (
            "ra,magnitude\n1,0\n",
            1,
            |k| matches!(k, K::Header(h) if h.contains("missing column dec")),
        ),
        ("", 1, |k| matches!(k, K::Empty)),
        ("ra,dec\n", 2, |k| matches!(k, K::NoRows)),
    ];
    for (text, line, check) in cases {
        let e = Catalog::from_csv(text).expect_err(text);
        assert_eq!(e.line, line, "{text:?}: {e}");
        assert!(check(&e.kind), "{text:?}: {:?}", e.kind);
        assert!(e.to_string().starts_with(&format!("catalog line {line}:")));
    }
}

#[test]
fn projection_reports_what_was_dropped() {
    // The bench is small: 1 degree of sky at LCO is 330 mm, so objects a few
    // arcminutes off the centre land outside the 19 robots' reach.
    let field = Field::lco(150.0, 2.0);
    let plane = FocalPlane::bench19();
    let start = Configuration::folded(plane.len());
    let mm_per_deg = field.plate_scale.mm_per_deg;
    let deg = |mm: f64| mm / mm_per_deg;
    let text = format!(
        "ra,dec,id\n150,{},1\n150,{},2\n150,{},3\n153,2,4\n",
        2.0 + deg(15.0),  // reachable
        2.0 + deg(300.0), // inside the field, beyond the bench
        2.0 + deg(0.5),   // within 7.6 mm of the centre base: robots around reach it
    );
    let catalog = Catalog::from_csv(&text).unwrap();
    let (targets, report) =
        catalog.reachable_targets(&field, &plane, &start, &ReachOptions::default());
    assert_eq!(
        report,
        CatalogReport {
            rows: 4,
            outside_field: 1,
            unreachable: 1,
            kept: 2
        }
    );
    let ids: Vec<u64> = targets.iter().map(|t| t.id).collect();
    assert_eq!(ids, vec![1, 3]);
    assert!((targets[0].pos.y - 15.0).abs() < 0.01, "{}", targets[0].pos);
}
