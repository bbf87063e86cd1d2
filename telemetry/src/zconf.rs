//! Zenoh configuration the Zenoh way: `-c FILE` (JSON5), `-m peer|client`, `-e ENDPOINT`,
//! `-l ENDPOINT`, `--no-multicast-scouting`, as Zenoh's own tools spell them.
//!
//! Defaults keep everything on loopback: peer mode, multicast scouting off (it would send UDP out
//! of the machine's interface), the bridge listening on `tcp/127.0.0.1:7447`, subscribers
//! connecting to it and listening only on a loopback port (a peer given no listen endpoint
//! listens on every interface).

use std::path::PathBuf;

/// The loopback endpoint the bridge listens on by default.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh configuration file (JSON5); the flags below override it.
    #[arg(short = 'c', long = "zenoh-config")]
    pub config: Option<PathBuf>,
    /// Zenoh mode.
    #[arg(short = 'm', long = "mode", value_parser = ["peer", "client"])]
    pub mode: Option<String>,
    /// Endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447 or a zenohd router.
    #[arg(short = 'e', long = "connect")]
    pub connect: Vec<String>,
    /// Endpoint to listen on (repeatable).
    #[arg(short = 'l', long = "listen")]
    pub listen: Vec<String>,
    /// Keep multicast scouting off even if the configuration file turns it on (it is off by
    /// default).
    #[arg(long = "no-multicast-scouting")]
    pub no_multicast_scouting: bool,
}

/// Whether a configuration makes a Zenoh client (of a router).
pub fn is_client(config: &zenoh::Config) -> bool {
    config.get_json("mode").is_ok_and(|m| m.contains("client"))
}

/// Which side of the bridge a process is on, for the default endpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Bridge,
    Subscriber,
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

impl ZenohArgs {
    /// The configuration for `side`.
    pub fn config(&self, side: Side) -> Result<zenoh::Config, String> {
        let mut c = match &self.config {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| format!("zenoh config {}: {e}", path.display()))?,
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, key: &str, value: &str| {
            c.insert_json5(key, value).map_err(|e| format!("zenoh config `{key}` = {value}: {e}"))
        };
        if self.config.is_none() || self.no_multicast_scouting {
            set(&mut c, "scouting/multicast/enabled", "false")?;
        }
        // A configuration file's mode stands unless -m says otherwise.
        if self.mode.is_some() || self.config.is_none() {
            let mode = self.mode.clone().unwrap_or_else(|| "peer".to_owned());
            set(&mut c, "mode", &format!("{mode:?}"))?;
        }
        // A client listens on nothing: it reaches everyone through its router.
        let client = self.mode.as_deref() == Some("client");
        let default_listen = match side {
            _ if client => Vec::new(),
            Side::Bridge => vec![DEFAULT_ENDPOINT.to_owned()],
            Side::Subscriber => vec!["tcp/127.0.0.1:0".to_owned()],
        };
        let default_connect = match side {
            Side::Bridge => Vec::new(),
            Side::Subscriber => vec![DEFAULT_ENDPOINT.to_owned()],
        };
        let listen = if self.listen.is_empty() { default_listen } else { self.listen.clone() };
        let connect = if self.connect.is_empty() { default_connect } else { self.connect.clone() };
        if self.config.is_none() || !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", &json_list(&listen))?;
        }
        if self.config.is_none() || !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", &json_list(&connect))?;
        }
        Ok(c)
    }

    /// Opens a subscriber-side session and subscribes to `selector`.
    pub fn subscribe(
        &self,
        selector: &str,
    ) -> Result<(zenoh::Session, zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>), String> {
        use zenoh::Wait as _;
        let session = zenoh::open(self.config(Side::Subscriber)?).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
        let subscriber = session.declare_subscriber(selector).wait().map_err(|e| format!("cannot subscribe to {selector}: {e}"))?;
        Ok((session, subscriber))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json(c: &zenoh::Config, key: &str) -> String {
        c.get_json(key).unwrap().replace(' ', "")
    }

    #[test]
    fn defaults_stay_on_loopback_and_a_client_listens_on_nothing() {
        let peer = ZenohArgs::default().config(Side::Bridge).unwrap();
        assert_eq!(json(&peer, "listen/endpoints"), r#"["tcp/127.0.0.1:7447"]"#);
        assert_eq!(json(&peer, "scouting/multicast/enabled"), "false");
        assert!(!is_client(&peer));
        let subscriber = ZenohArgs::default().config(Side::Subscriber).unwrap();
        assert_eq!((json(&subscriber, "listen/endpoints"), json(&subscriber, "connect/endpoints")), (r#"["tcp/127.0.0.1:0"]"#.into(), r#"["tcp/127.0.0.1:7447"]"#.into()));
        let args = ZenohArgs { mode: Some("client".into()), connect: vec!["tcp/10.9.0.1:7447".into()], ..Default::default() };
        for side in [Side::Bridge, Side::Subscriber] {
            let client = args.config(side).unwrap();
            assert!(is_client(&client));
            assert_eq!((json(&client, "listen/endpoints"), json(&client, "connect/endpoints")), ("[]".into(), r#"["tcp/10.9.0.1:7447"]"#.into()));
        }
    }
}
