//! The crate graph matches ARCHITECTURE.md: every workspace crate has a row in its layer
//! table, and every crate imports only crates of lower layers (no upward and no sideways
//! edges). Every file path ARCHITECTURE.md names exists.

use std::collections::BTreeMap;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The layer table of ARCHITECTURE.md: crate name -> (layer, path).
fn layers() -> BTreeMap<String, (u32, String)> {
    let text = read(&root().join("ARCHITECTURE.md"));
    let table = text.split("## Layers").nth(1).expect("ARCHITECTURE.md has a Layers section");
    let mut out = BTreeMap::new();
    for line in table.lines().skip_while(|l| !l.starts_with('|')).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (Some(layer), Some(path)) = (cells.get(1), cells.get(2)) else { continue };
        let Ok(layer) = layer.parse::<u32>() else { continue };
        let path = path.trim_matches('`').to_string();
        let name = path.rsplit('/').next().expect("a path").to_string();
        assert!(out.insert(name.clone(), (layer, path)).is_none(), "{name} twice in the layer table");
    }
    assert!(out.len() > 5, "the layer table was not found: {out:?}");
    out
}

/// The internal crates `manifest` depends on (normal and build dependencies).
fn internal_deps(manifest: &Path) -> Vec<String> {
    let doc: toml::Table = read(manifest).parse().unwrap_or_else(|e| panic!("{}: {e}", manifest.display()));
    ["dependencies", "build-dependencies"]
        .iter()
        .filter_map(|section| doc.get(*section).and_then(toml::Value::as_table))
        .flat_map(|t| t.keys().filter(|k| k.starts_with("loch-")).cloned().collect::<Vec<_>>())
        .collect()
}

#[test]
fn every_crate_imports_only_lower_layers() {
    let layers = layers();
    let workspace: toml::Table = read(&root().join("Cargo.toml")).parse().expect("Cargo.toml");
    let members: Vec<String> = workspace["workspace"]["members"]
        .as_array()
        .expect("members")
        .iter()
        .map(|m| m.as_str().expect("a path").to_string())
        .collect();
    for member in &members {
        let name = member.rsplit('/').next().expect("a path");
        let (_, path) =
            layers.get(name).unwrap_or_else(|| panic!("{member} has no row in ARCHITECTURE.md's layers"));
        assert_eq!(path, member, "{name}: the table's path");
    }
    assert_eq!(layers.len(), members.len(), "a table row for a crate not in the workspace: {layers:?}");
    let mut edges = 0;
    for (name, (layer, path)) in &layers {
        for dep in internal_deps(&root().join(path).join("Cargo.toml")) {
            let (dep_layer, _) =
                layers.get(&dep).unwrap_or_else(|| panic!("{name} imports {dep}, not in the table"));
            assert!(
                dep_layer < layer,
                "{name} (layer {layer}) imports {dep} (layer {dep_layer}): only lower layers may be imported"
            );
            edges += 1;
        }
    }
    assert!(edges > 20, "{edges} internal edges: the manifests were not read");
}

#[test]
fn every_path_architecture_names_exists() {
    let text = read(&root().join("ARCHITECTURE.md"));
    let mut checked = 0;
    for quoted in text.split('`').skip(1).step_by(2) {
        let looks_like_a_file = quoted.contains('/')
            && !quoted.contains(' ')
            && !quoted.contains('<')
            && [".rs", ".toml", ".md", ".json", ".mcap"].iter().any(|ext| quoted.ends_with(ext));
        if looks_like_a_file {
            assert!(root().join(quoted).exists(), "ARCHITECTURE.md names {quoted}, which does not exist");
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} paths found");
}
