//! The source switch of the capture service: the serial port and the NatNet client stay
//! connected for the service's whole life, and their data goes to the graph of the session
//! being recorded, if any. Between sessions it is counted and let go. The connections'
//! state (port open, the server's announcement) is handed to every new session's graph, so
//! a session started on a warm connection knows the server's version at once.

use kameo::actor::{Actor, ActorRef};
use kameo::message::{Context, Message};

use crate::board::{PortEvent, SerialBytes};
use crate::mocap::{Datagram, ServerAnnounced};
use stretchcap_actors::{Drain, Edge, StageContext};

/// The inputs of one session's graph.
#[derive(Clone, Debug)]
pub struct SessionInputs {
    /// The board's bytes.
    pub serial: Edge<SerialBytes>,
    /// The port's state changes.
    pub port: Edge<PortEvent>,
    /// The mocap's datagrams, if the graph has a mocap.
    pub datagrams: Option<Edge<Datagram>>,
    /// The mocap server's announcements, if the graph has a mocap.
    pub server: Option<Edge<ServerAnnounced>>,
}

/// Route the sources into this session's graph from now on.
#[derive(Debug)]
pub struct Attach(pub SessionInputs);

/// Stop routing into the current graph; once the reply comes, nothing more is sent to it.
#[derive(Debug)]
pub struct Detach;

/// The switch's arguments.
#[derive(Clone, Debug)]
pub struct SourceSwitchArgs {
    /// Its context (the service's meters: `source.*`).
    pub stage: StageContext,
}

/// The source switch.
pub struct SourceSwitch {
    args: SourceSwitchArgs,
    inputs: Option<SessionInputs>,
    port_open: bool,
    announced: Option<ServerAnnounced>,
}

impl Actor for SourceSwitch {
    type Args = SourceSwitchArgs;
    type Error = kameo::error::Infallible;

    async fn on_start(args: Self::Args, _: ActorRef<Self>) -> Result<Self, Self::Error> {
        args.stage.begin_epoch();
        Ok(SourceSwitch { args, inputs: None, port_open: false, announced: None })
    }

    // Its state is only assigned whole (the attached session, the port's state, the
    // last announcement): resume with it, so the open session keeps its sources, which
    // a rebuild from the args would detach until the next session.
    stretchcap_actors::stage_hooks!(resume);
}

impl SourceSwitch {
    fn count(&self, name: &str, n: u64) {
        self.args.stage.meters().add(name, n);
    }

    fn gauge(&self, name: &str, value: f64) {
        self.args.stage.meters().set(name, value);
    }
}

impl Message<SerialBytes> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, msg: SerialBytes, _: &mut Context<Self, ()>) {
        self.count("source.board.bytes", msg.bytes.len() as u64);
        self.gauge("source.board.last_data_ns", msg.host_time_ns.0 as f64);
        match &self.inputs {
            Some(i) => {
                let _ = i.serial.send(msg).await;
            }
            None => self.count("source.board.idle_bytes", msg.bytes.len() as u64),
        }
    }
}

impl Message<PortEvent> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, msg: PortEvent, _: &mut Context<Self, ()>) {
        match &msg {
            PortEvent::Opened { .. } => {
                self.port_open = true;
                self.count("source.board.opened", 1);
            }
            PortEvent::Lost { .. } => {
                self.port_open = false;
                self.count("source.board.lost", 1);
            }
        }
        self.gauge("source.board.connected", if self.port_open { 1.0 } else { 0.0 });
        if let Some(i) = &self.inputs {
            let _ = i.port.send(msg).await;
        }
    }
}

impl Message<Datagram> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, msg: Datagram, _: &mut Context<Self, ()>) {
        self.count("source.mocap.datagrams", 1);
        self.gauge("source.mocap.last_data_ns", msg.host_time_ns.0 as f64);
        match self.inputs.as_ref().and_then(|i| i.datagrams.as_ref()) {
            Some(d) => {
                let _ = d.send(msg).await;
            }
            None => self.count("source.mocap.idle_datagrams", 1),
        }
    }
}

impl Message<ServerAnnounced> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, msg: ServerAnnounced, _: &mut Context<Self, ()>) {
        self.count("source.mocap.announced", 1);
        self.announced = Some(msg.clone());
        if let Some(s) = self.inputs.as_ref().and_then(|i| i.server.as_ref()) {
            let _ = s.send(msg).await;
        }
    }
}

impl Message<Attach> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, Attach(inputs): Attach, _: &mut Context<Self, ()>) {
        if self.port_open {
            let now = self.args.stage.events().clock().now();
            let _ =
                inputs.port.send(PortEvent::Opened { host_time_ns: now, after_gap_ns: None, discarded_bytes: 0 }).await;
        }
        if let (Some(a), Some(s)) = (&self.announced, &inputs.server) {
            let _ = s.send(a.clone()).await;
        }
        self.inputs = Some(inputs);
    }
}

impl Message<Detach> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, _: Detach, _: &mut Context<Self, ()>) {
        self.inputs = None;
    }
}

impl Message<Drain> for SourceSwitch {
    type Reply = ();

    async fn handle(&mut self, _: Drain, _: &mut Context<Self, ()>) {}
}
