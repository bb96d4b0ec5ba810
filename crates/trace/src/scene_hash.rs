//! The scene hash of a tally header: SHA-256 over the resolved scene and the
//! optical and geometric data it is traced with, so a tally is continued or
//! merged only with its own kind.
//!
//! # Format
//! SHA-256 of the concatenation of, each preceded by its length as a
//! little-endian u64:
//! 1. the domain tag `stokes-scene-hash-v1`;
//! 2. the canonical scene: the resolved scene (after `--set` and
//!    `--concentration`) serialised to compact JSON by the CLI, with the `run`
//!    table removed — photons may grow, and the seed and mode are header
//!    fields of their own, checked with their own messages;
//! 3. the bytes of the `.spectra` file;
//! 4. the geometry: the `.ply` bytes, or the tag `analytic` for analytic
//!    geometry.

use sha2::{Digest, Sha256};

/// The geometry a scene is traced with.
#[derive(Debug, Clone, Copy)]
pub enum GeometrySource<'a> {
    /// The bytes of the `.ply` file, traced as its triangles.
    Mesh(&'a [u8]),
    /// The bytes of the `.ply` file, traced as the exact shape it declares.
    MeshExact(&'a [u8]),
    /// Exact analytic shapes from the scene.
    Analytic,
}

fn feed(h: &mut Sha256, part: &[u8]) {
    h.update((part.len() as u64).to_le_bytes());
    h.update(part);
}

/// See the module's `# Format`.
pub fn scene_hash(
    canonical_scene_json: &[u8],
    spectra_bytes: &[u8],
    geometry: GeometrySource<'_>,
) -> [u8; 32] {
    let mut h = Sha256::new();
    feed(&mut h, b"stokes-scene-hash-v1");
    feed(&mut h, canonical_scene_json);
    feed(&mut h, spectra_bytes);
    match geometry {
        GeometrySource::Mesh(b) => {
            feed(&mut h, b"mesh");
            feed(&mut h, b);
        }
        GeometrySource::MeshExact(b) => {
            feed(&mut h, b"mesh-exact");
            feed(&mut h, b);
        }
        GeometrySource::Analytic => feed(&mut h, b"analytic"),
    }
    h.finalize().into()
}

/// SHA-256 of `bytes` as 64 lowercase hex digits (the digest the `.ply`
/// records of a user's cap file).
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_counts_and_parts_do_not_run_together() {
        let base = scene_hash(b"{}", b"S", GeometrySource::Mesh(b"P"));
        assert_eq!(base, scene_hash(b"{}", b"S", GeometrySource::Mesh(b"P")));
        assert_ne!(base, scene_hash(b"{ }", b"S", GeometrySource::Mesh(b"P")));
        assert_ne!(base, scene_hash(b"{}", b"T", GeometrySource::Mesh(b"P")));
        assert_ne!(base, scene_hash(b"{}", b"S", GeometrySource::Mesh(b"Q")));
        assert_ne!(base, scene_hash(b"{}", b"S", GeometrySource::Analytic));
        // Length prefixes: moving a byte from one part to the next changes the hash.
        assert_ne!(
            scene_hash(b"{}S", b"", GeometrySource::Analytic),
            scene_hash(b"{}", b"S", GeometrySource::Analytic)
        );
    }
}
