//! DDS-Security the ROS 2 way. The variables SROS2 defines choose whether and how a participant
//! is secured, and which enclave of a keystore holds its files:
//!
//! - `ROS_SECURITY_ENABLE=true` turns security on (anything else: off, as in ROS 2);
//! - `ROS_SECURITY_STRATEGY=Enforce` refuses to start without a usable enclave; `Permissive`
//!   (ROS 2's default) starts unsecured with a warning instead;
//! - `ROS_SECURITY_KEYSTORE` is the keystore (`ros2 security create_keystore`, or
//!   `scripts/make_keystore.sh`), whose `enclaves/<enclave>/` folders hold
//!   [`ENCLAVE_FILES`];
//! - `ROS_SECURITY_ENCLAVE_OVERRIDE` names the enclave; without it, the node's fully qualified
//!   name (one enclave per node, as the SROS2 tutorials lay them out).
//!
//! With the cargo feature `security`, RustDDS's built-in plugins then authenticate every remote
//! participant against the identity CA, check its signed permissions for each topic, and encrypt
//! what the signed governance says to. Without the feature, `Enforce` is a start-up error.

use std::path::{Path, PathBuf};

/// The files of an enclave, as SROS2 names them (and RustDDS reads them).
pub const ENCLAVE_FILES: [&str; 6] =
    ["identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s"];

/// How a participant is secured.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Unsecured: security is off, or `Permissive` found no usable enclave (`warning` says why).
    Off { warning: Option<String> },
    /// Secured with the files of this enclave folder.
    Enclave { dir: PathBuf, enclave: String },
}

/// Why security that was asked for cannot be set up.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SecurityError {
    #[error("ROS_SECURITY_STRATEGY={0:?} is neither Enforce nor Permissive")]
    Strategy(String),
    #[error(
        "ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set: point it at an SROS2 keystore \
         (`ros2 security create_keystore`, or scripts/make_keystore.sh)"
    )]
    NoKeystore,
    #[error(
        "enclave {enclave} of keystore {keystore}: {file} is missing in {dir}: create the enclave \
         (`ros2 security create_enclave {keystore} {enclave}`, or scripts/make_keystore.sh) or set \
         ROS_SECURITY_ENCLAVE_OVERRIDE to one that exists"
    )]
    Missing { keystore: String, enclave: String, file: &'static str, dir: String },
    #[error(
        "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce, but this build has no DDS-Security: \
         build smoke_seg_node with `--features security`"
    )]
    NotBuilt,
}

/// [`resolve`] with the process's environment.
pub fn from_env(fully_qualified_name: &str) -> Result<Security, SecurityError> {
    resolve(|k| std::env::var(k).ok(), fully_qualified_name, cfg!(feature = "security"))
}

/// The security of a participant whose node is `fully_qualified_name`, from the variables `var`
/// gives; `built` says whether this build has DDS-Security.
pub fn resolve(
    var: impl Fn(&str) -> Option<String>,
    fully_qualified_name: &str,
    built: bool,
) -> Result<Security, SecurityError> {
    if var("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Security::Off { warning: None });
    }
    let enforce = match var("ROS_SECURITY_STRATEGY").as_deref() {
        Some("Enforce") => true,
        None | Some("") | Some("Permissive") => false,
        Some(other) => return Err(SecurityError::Strategy(other.into())),
    };
    let found =
        enclave(&var, fully_qualified_name).and_then(|s| if built { Ok(s) } else { Err(SecurityError::NotBuilt) });
    match found {
        Ok(s) => Ok(s),
        Err(e) if enforce => Err(e),
        Err(e) => {
            Ok(Security::Off { warning: Some(format!("ROS_SECURITY_STRATEGY=Permissive: running unsecured: {e}")) })
        }
    }
}

/// The enclave folder the variables name, with every file of [`ENCLAVE_FILES`] in it.
fn enclave(var: &impl Fn(&str) -> Option<String>, fully_qualified_name: &str) -> Result<Security, SecurityError> {
    let keystore = var("ROS_SECURITY_KEYSTORE").filter(|k| !k.is_empty()).ok_or(SecurityError::NoKeystore)?;
    let enclave = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .filter(|e| !e.is_empty())
        .unwrap_or_else(|| fully_qualified_name.to_string());
    let dir = Path::new(&keystore).join("enclaves").join(enclave.trim_start_matches('/'));
    if let Some(file) = ENCLAVE_FILES.iter().find(|f| !dir.join(f).is_file()) {
        return Err(SecurityError::Missing { keystore, enclave, file, dir: dir.display().to_string() });
    }
    Ok(Security::Enclave { dir, enclave })
}

/// `options` with the enclave's files (keys without a password, as SROS2 writes them).
#[cfg(feature = "security")]
pub fn apply(options: ros2_client::ContextOptions, security: &Security) -> ros2_client::ContextOptions {
    match security {
        Security::Enclave { dir, .. } => options.enable_security(dir, String::new()),
        Security::Off { .. } => options,
    }
}

/// Without DDS-Security only [`Security::Off`] can reach here ([`resolve`] refuses the rest).
#[cfg(not(feature = "security"))]
pub fn apply(options: ros2_client::ContextOptions, _security: &Security) -> ros2_client::ContextOptions {
    options
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn vars(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| m.get(k).cloned()
    }

    fn keystore_with(enclave: &str) -> PathBuf {
        let root = std::env::temp_dir().join(format!("smoke_seg_keystore_{}_{}", std::process::id(), enclave.len()));
        let dir = root.join("enclaves").join(enclave.trim_start_matches('/'));
        std::fs::create_dir_all(&dir).expect("dir");
        for f in ENCLAVE_FILES {
            std::fs::write(dir.join(f), "x").expect("file");
        }
        root
    }

    #[test]
    fn security_is_off_unless_enabled() {
        assert_eq!(resolve(vars(&[]), "/n", true), Ok(Security::Off { warning: None }));
        assert_eq!(resolve(vars(&[("ROS_SECURITY_ENABLE", "1")]), "/n", false), Ok(Security::Off { warning: None }));
    }

    #[test]
    fn the_enclave_is_the_override_or_the_node_name_and_must_hold_every_file() {
        let ks = keystore_with("/uav1/smoke_seg_node");
        let k = ks.to_str().expect("path");
        let on = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Enforce"), ("ROS_SECURITY_KEYSTORE", k)];
        let s = resolve(vars(&on), "/uav1/smoke_seg_node", true).expect("enclave");
        assert_eq!(
            s,
            Security::Enclave { dir: ks.join("enclaves/uav1/smoke_seg_node"), enclave: "/uav1/smoke_seg_node".into() }
        );
        let mut with_override = on.to_vec();
        with_override.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/uav1/smoke_seg_node"));
        assert!(matches!(resolve(vars(&with_override), "/other", true), Ok(Security::Enclave { .. })));
        let e = resolve(vars(&on), "/other", true).expect_err("no such enclave");
        assert!(e.to_string().contains("identity_ca.cert.pem is missing") && e.to_string().contains("/other"), "{e}");
        std::fs::remove_file(ks.join("enclaves/uav1/smoke_seg_node/permissions.p7s")).expect("rm");
        let e = resolve(vars(&on), "/uav1/smoke_seg_node", true).expect_err("incomplete enclave");
        assert!(e.to_string().contains("permissions.p7s is missing"), "{e}");
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_unsecured_with_a_warning() {
        let enforce = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Enforce")];
        assert_eq!(resolve(vars(&enforce), "/n", true), Err(SecurityError::NoKeystore));
        let ks = keystore_with("/n");
        let k = ks.to_str().expect("path");
        let built_without = [enforce[0], enforce[1], ("ROS_SECURITY_KEYSTORE", k)];
        assert_eq!(resolve(vars(&built_without), "/n", false), Err(SecurityError::NotBuilt));
        let permissive = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", k)];
        match resolve(vars(&permissive), "/n", false) {
            Ok(Security::Off { warning: Some(w) }) => assert!(w.contains("--features security"), "{w}"),
            other => panic!("permissive without the feature runs unsecured: {other:?}"),
        }
        let bad = [("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Strict")];
        assert_eq!(resolve(vars(&bad), "/n", true), Err(SecurityError::Strategy("Strict".into())));
    }
}
