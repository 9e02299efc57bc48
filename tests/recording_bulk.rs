//! A recording that is only saved (`RecordingSink::live` false: steps sent in bulk at each
//! figure's end, flushes not waited for) holds the same rows as one written for a live viewer
//! (steps every 50 ms and before each curve), in fewer chunks, and is complete (footer and all)
//! once `finish` returns; its layout is the final one only (a live recording also carries the
//! layout planned before the first curve).

use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, figure_start, Workspace};
use mountfrf::sinks::recording::RecordingSink;
use rerun::dataframe::external::re_chunk_store::{ChunkStore, ChunkStoreConfig};
use rerun::external::re_log_types::StoreKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const SCENARIOS: [&str; 2] = ["data/scenarios/fig7.toml", "data/scenarios/fig5.toml"];

fn record(live: bool, path: &Path) {
    let rec = rerun::RecordingStreamBuilder::new("mountfrf").save(path).unwrap();
    let mut sink = RecordingSink::new(rec);
    sink.live = live;
    let scenarios: Vec<Scenario> = SCENARIOS.iter().map(|p| Scenario::from_file(Path::new(p)).unwrap()).collect();
    sink.plan(&scenarios.iter().map(figure_start).collect::<Vec<_>>());
    let mut ws = Workspace::default();
    for s in &scenarios {
        compute_figure(s, &mut ws, &mut sink).unwrap();
        sink.flush();
    }
    sink.send_blueprint();
    sink.finish();
    assert!(sink.errors().is_empty(), "{:?}", sink.errors());
    // The stream is still open: `finish` itself wrote the footer, the file ends with it.
    let bytes = std::fs::read(path).unwrap();
    let tail = &bytes[bytes.len().saturating_sub(64)..];
    assert!(tail.windows(8).any(|w| w == b"RRF2FOOT"), "{}: no footer after finish", path.display());
    drop(sink);
    assert_eq!(std::fs::read(path).unwrap(), bytes, "nothing is written after finish");
}

/// What the recording holds: (entity, timeline or "static") -> sorted rows (time, scalar bits or
/// NaN-free placeholder), plus the number of chunks of the recording store and of `/monitor/*`.
struct Held {
    rows: BTreeMap<(String, String), Vec<(i64, Vec<u64>)>>,
    entity_rows: BTreeMap<String, usize>,
    chunks: usize,
    monitor_chunks: usize,
    /// Each blueprint store's entities (the layout's containers and views, with their parts).
    blueprints: Vec<std::collections::BTreeSet<String>>,
}

fn read(path: &Path) -> Held {
    let file = std::fs::File::open(path).unwrap();
    let stores = ChunkStore::handle_from_rrd_reader(&ChunkStoreConfig::ALL_DISABLED, file).expect("a valid .rrd");
    let mut held = Held {
        rows: BTreeMap::new(),
        entity_rows: BTreeMap::new(),
        chunks: 0,
        monitor_chunks: 0,
        blueprints: Vec::new(),
    };
    for (id, store) in stores {
        if id.kind() == StoreKind::Blueprint {
            let entities = store.read().iter_physical_chunks().map(|c| c.entity_path().to_string()).collect();
            held.blueprints.push(entities);
            continue;
        }
        for chunk in store.read().iter_physical_chunks() {
            let entity = chunk.entity_path().to_string();
            held.chunks += 1;
            if entity.starts_with("/monitor/") {
                held.monitor_chunks += 1;
            }
            // Static rows: the store keeps the last one of an entity (a figure's notes are
            // logged twice), in however many rows the writer batched them: the entity counts.
            let rows = if chunk.is_static() { 0 } else { chunk.num_rows() };
            *held.entity_rows.entry(entity.clone()).or_default() += rows;
            let Some(c) = chunk.components_identifiers().find(|c| c.as_str().ends_with("scalars")) else { continue };
            let values: Vec<Vec<u64>> =
                chunk.iter_slices::<f64>(c).map(|s| s.iter().map(|v| v.to_bits()).collect()).collect();
            for (name, col) in chunk.timelines() {
                let rows = held.rows.entry((entity.clone(), name.to_string())).or_default();
                rows.extend(col.times_raw().iter().copied().zip(values.iter().cloned()));
            }
        }
    }
    for rows in held.rows.values_mut() {
        rows.sort();
    }
    held
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("mountfrf-bulk-{name}-{}.rrd", std::process::id()))
}

#[test]
fn a_saved_only_recording_holds_the_live_ones_rows_in_fewer_chunks() {
    let (live_path, bulk_path) = (temp("live"), temp("bulk"));
    record(true, &live_path);
    record(false, &bulk_path);
    let (live, bulk) = (read(&live_path), read(&bulk_path));
    let steps = live.rows.get(&("/monitor/freq_hz".to_string(), "continuation_step".to_string())).map_or(0, Vec::len);
    assert!(steps > 1000, "the monitor holds the continuation steps: {steps}");
    assert!(live.rows.len() > 50, "{} scalar columns", live.rows.len());
    assert_eq!(live.rows.keys().collect::<Vec<_>>(), bulk.rows.keys().collect::<Vec<_>>());
    for (key, rows) in &live.rows {
        assert!(rows == &bulk.rows[key], "{key:?}: the rows differ");
    }
    assert_eq!(live.entity_rows, bulk.entity_rows, "the entities and their temporal rows (logs, level sets too)");
    assert!(
        bulk.monitor_chunks * 4 <= live.monitor_chunks,
        "monitor chunks: {} in bulk, {} live",
        bulk.monitor_chunks,
        live.monitor_chunks
    );
    assert!(bulk.chunks < live.chunks);
    // The saved-only recording has the final layout alone; the live one the planned layout too,
    // whose views lack the axis ranges (`TimeAxis`, `ScalarAxis`) that the final one gives.
    assert_eq!(live.blueprints.len(), 2, "live: the planned and the final layout");
    assert_eq!(bulk.blueprints.len(), 1, "saved only: the final layout");
    let final_live = live.blueprints.iter().max_by_key(|b| b.len()).unwrap();
    assert!(final_live.iter().any(|e| e.ends_with("/ScalarAxis")), "{final_live:?}");
    assert_eq!(&bulk.blueprints[0], final_live, "the same final layout");
    for p in [&live_path, &bulk_path] {
        std::fs::remove_file(p).ok();
    }
}
