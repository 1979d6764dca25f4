//! `moodcast devices`: what OpenNI2 sees and whether NiTE2 loads, with what to install
//! when something is missing.

use crate::config::Config;

/// Show the depth cameras OpenNI2 sees (URIs, drivers) and whether NiTE2 loads.
///
/// When nothing is found it says what to install: libfreenect's OpenNI2 driver (Kinect v1),
/// libfreenect2's (Kinect v2), Orbbec's OpenNI2 SDK, and NiTE2. Exits non-zero when no
/// device is usable or NiTE2 does not load.
///
/// Examples:
///   moodcast devices
///   moodcast devices --open Dummy
///   moodcast devices --nite2 ~/NiTE-Linux-x64-2.2/Redist
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Also open this device URI and list its sensors and video modes ("Dummy" is
    /// OpenNI2's test device; default: capture.device_uri when set).
    #[arg(long, value_name = "URI")]
    pub open: Option<String>,
    /// NiTE2's Redist folder or libNiTE2.so [config: capture.nite2_path].
    #[arg(long, value_name = "PATH")]
    pub nite2: Option<String>,
}

#[cfg(not(feature = "kinect"))]
pub fn run(_args: Args, _config: &Config) -> anyhow::Result<()> {
    anyhow::bail!("{}", crate::capture::kinect::NOT_BUILT)
}

#[cfg(feature = "kinect")]
pub fn run(args: Args, config: &Config) -> anyhow::Result<()> {
    use crate::capture::nite::{self, NiteLibrary};
    use crate::capture::openni::{self, OpenNi};

    let mut problems: Vec<String> = Vec::new();
    let mut usable_device = false;

    match OpenNi::initialize() {
        Err(e) => problems.push(format!("{e}\n{}", openni::INSTALL_HINTS)),
        Ok(ni) => {
            let (major, minor) = openni::HEADERS_VERSION;
            println!(
                "OpenNI2 {} (moodcast was built against its {major}.{minor} headers)",
                ni.version()
            );
            match ni.devices() {
                Err(e) => problems.push(e.to_string()),
                Ok(devices) if devices.is_empty() => {
                    println!("devices: none");
                }
                Ok(devices) => {
                    usable_device = true;
                    println!("devices: {}", devices.len());
                    for d in &devices {
                        println!(
                            "  {}  {} {}  usb {:04x}:{:04x}  driver: {}",
                            d.uri,
                            d.vendor,
                            d.name,
                            d.usb_vendor_id,
                            d.usb_product_id,
                            d.driver()
                        );
                    }
                }
            }
            let uri = args.open.clone().or_else(|| {
                let u = config.capture.device_uri.trim();
                (!u.is_empty()).then(|| u.to_string())
            });
            if let Some(uri) = uri {
                match ni.open(&uri) {
                    Err(e) => problems.push(e.to_string()),
                    Ok(device) => {
                        usable_device = true;
                        let i = device.info();
                        println!(
                            "opened {}: vendor {:?}, name {:?}, driver: {}",
                            i.uri,
                            i.vendor,
                            i.name,
                            i.driver()
                        );
                        for s in device.sensors() {
                            let modes: Vec<String> = s
                                .modes
                                .iter()
                                .map(|m| {
                                    format!(
                                        "{}x{} @ {} Hz {}",
                                        m.width,
                                        m.height,
                                        m.fps,
                                        m.format_name()
                                    )
                                })
                                .collect();
                            println!("  {}: {}", s.kind.name(), modes.join(", "));
                        }
                    }
                }
            }
            if !usable_device {
                problems.push(format!(
                    "OpenNI2 sees no device. (Its test device is not listed: `moodcast devices --open Dummy` opens it.)\n{}",
                    openni::INSTALL_HINTS
                ));
            }
        }
    }

    let nite2_path = args.nite2.as_deref().unwrap_or(&config.capture.nite2_path);
    let looked: Vec<String> = nite::candidates(nite2_path)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    println!("NiTE2: looking in {}", looked.join(", "));
    match NiteLibrary::load(nite2_path) {
        Err(e) => problems.push(e.to_string()),
        Ok(lib) => {
            let at = lib
                .path()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "the library search path".into());
            println!("NiTE2 {} loaded from {at}", lib.version());
            match lib.data_dir() {
                Ok(None) => println!("NiTE2 data: {} in the working directory", nite::DATA_FILE),
                Ok(Some(dir)) => println!("NiTE2 data: {}", dir.join(nite::DATA_FILE).display()),
                Err(e) => problems.push(e.to_string()),
            }
        }
    }

    println!("{}", crate::post::fingers::SOURCES_OF_HAND_STATES);
    if problems.is_empty() {
        println!(
            "ready: `moodcast stream --source kinect` and `moodcast record --source kinect --out session.mcr`"
        );
        return Ok(());
    }
    println!();
    for p in &problems {
        println!("problem: {p}\n");
    }
    anyhow::bail!(
        "{} problem(s) stop the kinect source (see above); other trackers can still feed moodcast with `--source osc:7110`",
        problems.len()
    )
}
