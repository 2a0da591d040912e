//! The native EPS written as an FMU (FMI 3.0 Co-Simulation): the archive around `eps-fmu`'s
//! shared library and its modelDescription.xml (docs/plants.md, "The EPS as an FMU").

use rig_vocab::RigError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The file name cargo gives `eps-fmu`'s shared library.
const LIBRARY: &str = "libeps_fmu.so";

/// Where a build put `eps-fmu`'s shared library: beside the running executable (cargo builds
/// it with plant-proc, in the same profile's folder), or in that folder's `deps/`.
pub fn library_beside(exe: &Path) -> Result<PathBuf, RigError> {
    let dir = exe.parent().unwrap_or(Path::new("."));
    [dir.join(LIBRARY), dir.join("deps").join(LIBRARY)]
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            RigError::usage(format!(
                "export-fmu: no {LIBRARY} in {} (build it with plant-proc: cargo build -p eps-fmu \
                 in the same profile)",
                dir.display()
            ))
        })
}

/// Writes `out`: modelDescription.xml, and `library` as binaries/x86_64-linux/eps.so. An
/// existing `out` is replaced only with `force`; the archive is written beside it and renamed,
/// so a failed export leaves no half file.
pub fn write_eps_fmu(out: &Path, library: &Path, force: bool) -> Result<(), RigError> {
    if out.exists() && !force {
        return Err(RigError::usage(format!(
            "--out {}: the file exists (pass --force to replace it)",
            out.display()
        )));
    }
    let md = eps_fmu::model_description().map_err(|e| RigError::run(format!("export-fmu: {e}")))?;
    let so = std::fs::read(library)
        .map_err(|e| RigError::usage(format!("export-fmu: {}: {e}", library.display())))?;
    let tmp = out.with_extension("fmu.partial");
    let io = |e: &dyn std::fmt::Display| RigError::usage(format!("--out {}: {e}", out.display()));
    let file = std::fs::File::create(&tmp).map_err(|e| io(&e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default();
    let binary = format!("binaries/x86_64-linux/{}.so", eps_fmu::MODEL_IDENTIFIER);
    let written = (|| -> zip::result::ZipResult<()> {
        zip.start_file("modelDescription.xml", opts)?;
        zip.write_all(md.as_bytes())?;
        zip.start_file(binary, opts)?;
        zip.write_all(&so)?;
        zip.finish()?;
        Ok(())
    })();
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, out).map_err(Into::into)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&e));
    }
    Ok(())
}
