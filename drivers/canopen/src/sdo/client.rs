//! The SDO client: one transfer at a time over the wire format of [`super`], each response
//! awaited within its timeout; expedited or segmented by the value's size, aborts both ways.

use super::*;

/// What a finished transfer gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Done {
    /// The uploaded value (an expedited upload).
    Uploaded(Address, Value),
    /// The uploaded bytes (a segmented upload).
    UploadedBytes(Address, Vec<u8>),
    /// The download was confirmed.
    Downloaded(Address),
}

/// Where a pending transfer is.
#[derive(Debug, Clone)]
pub(crate) enum Phase {
    /// The initiate was sent; its response is awaited.
    Initiated,
    /// Segmented upload: the segment request with this toggle was sent.
    Uploading { toggle: bool, size: Option<u32> },
    /// Segmented download: the segment with this toggle was sent, `sent` bytes so far.
    Downloading { toggle: bool, sent: usize },
}

#[derive(Debug, Clone)]
pub(crate) struct Transfer {
    request: Request,
    address: Address,
    phase: Phase,
    /// When the last frame of the transfer was sent (each response has the full timeout).
    since: Duration,
    /// Segmented upload: the bytes so far; segmented download: all the bytes to send.
    data: Vec<u8>,
}

/// The SDO client of one server node: one transfer at a time, expedited or segmented, with a
/// timeout on every response after which it aborts with 0x05040000 (CiA 301 §7.2.4.3.17).
#[derive(Debug, Clone)]
pub struct SdoClient {
    node: NodeId,
    timeout: Duration,
    pending: Option<Transfer>,
    /// The next frame of a segmented transfer, sent by the owner ([`SdoClient::take_outgoing`]).
    outgoing: Option<Frame>,
}

impl SdoClient {
    /// A client for `node` that waits `timeout` for each response.
    pub fn new(node: NodeId, timeout: Duration) -> Self {
        Self {
            node,
            timeout,
            pending: None,
            outgoing: None,
        }
    }

    /// The server node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// True while a transfer waits for a response.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Starts a transfer: the request frame to send. An upload becomes segmented when the
    /// server answers so; the next segment requests come from [`SdoClient::take_outgoing`].
    pub fn start(&mut self, request: Request, now: Duration) -> Result<Frame, SdoError> {
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        match request {
            Request::Upload(a) | Request::Download(a, _) => {
                self.pending = Some(Transfer {
                    request,
                    address: a,
                    phase: Phase::Initiated,
                    since: now,
                    data: Vec::new(),
                });
            }
            Request::Abort(..) => {}
            Request::DownloadInitiate(..)
            | Request::DownloadSegment(_)
            | Request::UploadSegment(_) => {
                // The segments belong to a transfer the client runs itself
                // ([`SdoClient::start_download`] for a segmented download).
                let f = request.frame(self.node);
                return Err(SdoError::Command {
                    id: f.id(),
                    cs: f.data()[0],
                });
            }
        }
        Ok(request.frame(self.node))
    }

    /// Starts a download of `data`: expedited for 1-4 bytes, segmented for more (up to
    /// [`MAX_SEGMENTED`]). Returns the initiate frame.
    pub fn start_download(
        &mut self,
        address: Address,
        data: &[u8],
        now: Duration,
    ) -> Result<Frame, SdoError> {
        if let Some(v) = Value::new(data) {
            return self.start(Request::Download(address, v), now);
        }
        if let Some(p) = &self.pending {
            return Err(SdoError::Busy {
                node: self.node.get(),
                pending: p.address,
            });
        }
        if data.is_empty() || data.len() > MAX_SEGMENTED {
            return Err(SdoError::Size {
                node: self.node.get(),
                address,
                expected: format!("1..={MAX_SEGMENTED} bytes to download"),
                found: data.len(),
            });
        }
        let request = Request::DownloadInitiate(address, data.len() as u32);
        self.pending = Some(Transfer {
            request,
            address,
            phase: Phase::Initiated,
            since: now,
            data: data.to_vec(),
        });
        Ok(request.frame(self.node))
    }

    /// The next frame of a segmented transfer, if one is due.
    pub fn take_outgoing(&mut self) -> Option<Frame> {
        self.outgoing.take()
    }

    /// Feeds a frame from the bus at `now`: `None` if it is not this server's SDO response,
    /// nothing is pending, or a segmented transfer goes on (its next frame is then in
    /// [`SdoClient::take_outgoing`]); else the transfer's result (which ends it).
    pub fn on_frame(&mut self, frame: &Frame, now: Duration) -> Option<Result<Done, SdoError>> {
        if frame.id() != cob::SDO_TX + self.node.get() as u16 {
            return None;
        }
        let mut t = self.pending.take()?;
        let node = self.node.get();
        let response = match Response::decode(frame) {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        if let Response::Abort(found, code) = response {
            return Some(if found == t.address {
                Err(SdoError::Aborted {
                    node,
                    address: found,
                    code,
                })
            } else {
                Err(SdoError::Mismatch {
                    node,
                    expected: t.address,
                    found,
                })
            });
        }
        if let Some(found) = response.address()
            && found != t.address
        {
            return Some(Err(SdoError::Mismatch {
                node,
                expected: t.address,
                found,
            }));
        }
        let (address, me) = (t.address, self.node);
        let kind = |expected: &'static str| SdoError::Kind {
            node,
            address,
            expected,
            found: response,
        };
        let abort = |code: AbortCode| Request::Abort(address, code).frame(me);
        match (t.request, t.phase.clone(), response) {
            (Request::Upload(_), Phase::Initiated, Response::Uploaded(a, v)) => {
                Some(Ok(Done::Uploaded(a, v)))
            }
            (Request::Upload(_), Phase::Initiated, Response::UploadInitiated(_, size)) => {
                if size.is_some_and(|n| n as usize > MAX_SEGMENTED) {
                    self.outgoing = Some(abort(AbortCode(0x0504_0005)));
                    return Some(Err(SdoError::Size {
                        node,
                        address: t.address,
                        expected: format!("at most {MAX_SEGMENTED} bytes"),
                        found: size.unwrap_or(0) as usize,
                    }));
                }
                self.outgoing = Some(Request::UploadSegment(false).frame(self.node));
                t.phase = Phase::Uploading {
                    toggle: false,
                    size,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Upload(_), Phase::Uploading { toggle, size }, Response::UploadSegment(g)) => {
                if g.toggle != toggle {
                    self.outgoing = Some(abort(AbortCode(0x0503_0000)));
                    return Some(Err(SdoError::Toggle {
                        node,
                        address: t.address,
                        expected: toggle as u8,
                    }));
                }
                t.data.extend_from_slice(g.data());
                let over =
                    t.data.len() > MAX_SEGMENTED || size.is_some_and(|n| t.data.len() > n as usize);
                if over || (g.last && size.is_some_and(|n| t.data.len() != n as usize)) {
                    if over {
                        self.outgoing = Some(abort(AbortCode(0x0504_0005)));
                    }
                    return Some(Err(SdoError::Size {
                        node,
                        address: t.address,
                        expected: size.map_or(format!("at most {MAX_SEGMENTED} bytes"), |n| {
                            format!("the {n} bytes indicated")
                        }),
                        found: t.data.len(),
                    }));
                }
                if g.last {
                    return Some(Ok(Done::UploadedBytes(t.address, t.data)));
                }
                self.outgoing = Some(Request::UploadSegment(!toggle).frame(self.node));
                t.phase = Phase::Uploading {
                    toggle: !toggle,
                    size,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Download(..), Phase::Initiated, Response::Downloaded(a)) => {
                Some(Ok(Done::Downloaded(a)))
            }
            (Request::DownloadInitiate(..), Phase::Initiated, Response::Downloaded(_)) => {
                let n = t.data.len().min(7);
                let g = Segment::new(false, n == t.data.len(), &t.data[..n]).expect("<= 7");
                self.outgoing = Some(Request::DownloadSegment(g).frame(self.node));
                t.phase = Phase::Downloading {
                    toggle: false,
                    sent: n,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (
                Request::DownloadInitiate(..),
                Phase::Downloading { toggle, sent },
                Response::DownloadSegmentAck(acked),
            ) => {
                if acked != toggle {
                    self.outgoing = Some(abort(AbortCode(0x0503_0000)));
                    return Some(Err(SdoError::Toggle {
                        node,
                        address: t.address,
                        expected: toggle as u8,
                    }));
                }
                if sent == t.data.len() {
                    return Some(Ok(Done::Downloaded(t.address)));
                }
                let n = (t.data.len() - sent).min(7);
                let last = sent + n == t.data.len();
                let g = Segment::new(!toggle, last, &t.data[sent..sent + n]).expect("<= 7");
                self.outgoing = Some(Request::DownloadSegment(g).frame(self.node));
                t.phase = Phase::Downloading {
                    toggle: !toggle,
                    sent: sent + n,
                };
                t.since = now;
                self.pending = Some(t);
                None
            }
            (Request::Upload(_), ..) => Some(Err(kind("upload"))),
            _ => Some(Err(kind("download"))),
        }
    }

    /// At `now`: if the pending transfer has timed out, ends it and returns the error and the
    /// abort frame to send.
    pub fn poll(&mut self, now: Duration) -> Option<(SdoError, Frame)> {
        let t = self.pending.as_ref()?;
        if now.saturating_sub(t.since) <= self.timeout {
            return None;
        }
        let address = t.address;
        self.pending = None;
        self.outgoing = None;
        let abort = Request::Abort(address, AbortCode::TIMEOUT).frame(self.node);
        Some((
            SdoError::Timeout {
                node: self.node.get(),
                address,
                timeout: self.timeout,
            },
            abort,
        ))
    }
}
