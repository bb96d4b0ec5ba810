//! The `.spectra` byte format: exact round trip and typed refusals of
//! foreign, truncated, corrupt, future-version and padded files.

use medium::component::{
    bulk, particle_bins, particles, DependentScattering, ParticleModel, PhaseModel,
};
use medium::fluorescence::kasha;
use medium::optics::{decode, encode, FormatError, Provenance, SpectraFile};
use medium::size::SizeDistribution;
use medium::OpticalData;
use spectra::WavelengthGrid;

fn sample() -> SpectraFile {
    let grid = WavelengthGrid::uniform(400.0, 600.0, 50.0).unwrap();
    let n = grid.len();
    let model = ParticleModel {
        size: SizeDistribution::Monodisperse { diameter_um: 3.0 },
        volume_fraction: 0.1,
        dependent_scattering: DependentScattering::PercusYevick,
        phase: PhaseModel::Mie,
    };
    let bins = particle_bins(
        &grid,
        &model,
        &[2.0; 5],
        &[1e-3, 1e-3, 0.0, 0.0, 0.0],
        &[1.5; 5],
        "p",
    )
    .unwrap();
    let fl = kasha(
        &grid,
        &[0.0, 0.0, 1.0, 1.0, 0.5],
        &[0.9; 5],
        &bins.sigma_abs_mm2,
        false,
        "f",
    )
    .unwrap();
    let p = particles("particles #0", bins, &model, Some(fl));
    let b = bulk("bulk #1", vec![2.0; n], 0.3, vec![0.01; n], None, "b").unwrap();
    SpectraFile {
        provenance: Provenance {
            producer: "test".into(),
            scene_name: "s".into(),
            scene_json: "{}".into(),
            optical_scene_json: "{}".into(),
            optical_scene_sha256: Provenance::optical_hash("{}"),
        },
        optics: OpticalData {
            grid,
            source_photon_pdf: vec![0.2; 5],
            source_mean_photon_energy_j: 4e-19,
            die_reflectance: vec![0.6; 5],
            substrate_reflectance: Some(vec![0.1; 5]),
            cap_index: vec![1.5; 5],
            cap_absorption_per_mm: vec![0.0; 5],
            components: vec![p, b],
        },
    }
}

#[test]
fn round_trip_is_exact() {
    let f = sample();
    let bytes = encode(&f);
    assert_eq!(&bytes[..8], b"STOKESSP");
    assert_eq!(decode(&bytes).unwrap(), f);
}

#[test]
fn damaged_files_give_typed_errors() {
    let bytes = encode(&sample());
    assert!(matches!(decode(b"GIF89a...."), Err(FormatError::BadMagic)));
    assert!(matches!(
        decode(&bytes[..30]),
        Err(FormatError::Truncated { .. })
    ));
    assert!(matches!(
        decode(&bytes[..bytes.len() - 1]),
        Err(FormatError::Truncated { .. })
    ));
    let mut padded = bytes.clone();
    padded.push(0);
    assert!(matches!(
        decode(&padded),
        Err(FormatError::TrailingBytes { extra: 1 })
    ));
    let mut corrupt = bytes.clone();
    let i = bytes.len() / 2;
    corrupt[i] ^= 1;
    assert!(matches!(decode(&corrupt), Err(FormatError::Checksum)));
    let mut future = bytes.clone();
    let next = medium::optics::FORMAT_VERSION + 1;
    future[8..12].copy_from_slice(&next.to_le_bytes());
    let e = decode(&future).unwrap_err();
    assert!(matches!(e, FormatError::UnsupportedVersion { found } if found == next));
    assert!(e.to_string().contains("re-run `stokes spectra`"));
}
