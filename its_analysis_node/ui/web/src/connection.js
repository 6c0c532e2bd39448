// The page's side of the Foxglove WebSocket protocol: topics in, services and client-published
// messages out. Messages are kept raw as they arrive and decoded only when the page draws them.

import { FoxgloveClient } from "@foxglove/ws-protocol";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

// The Foxglove SDK's server speaks the ws-protocol under this name (the same protocol as
// foxglove.websocket.v1, renamed); the client library accepts whichever the socket negotiated.
const SUBPROTOCOL = "foxglove.sdk.v1";
const encoder = new TextEncoder();
const decoder = new TextDecoder();
const FRAMES_ALIGN = 8; // [bytes] a /its/ui/frames reply's messages start on this (frames.py ALIGN)
// A connection lost (the bridge stopped, the network cut off) is made again by itself: after
// RETRY_MS, doubling up to RETRY_MAX_MS; an attempt that has not opened in CONNECT_TIMEOUT_MS is
// given up (a connection attempt into a cut-off network otherwise waits for TCP's own timeout,
// minutes).
const RETRY_MS = 250;
const RETRY_MAX_MS = 2000;
const CONNECT_TIMEOUT_MS = 3000;

export class Connection {
  constructor(url) {
    this.url = url;
    this.channels = new Map(); // topic -> channel
    this.readers = new Map(); // topic -> MessageReader
    this.handlers = new Map(); // topic -> callback(DataView, receivedAt)
    this.subscriptions = new Map(); // subscription id -> topic
    this.services = new Map(); // name -> service
    this.pending = new Map(); // call id -> {resolve, reject}
    this.clientChannels = new Map(); // topic -> client channel id
    this.nextCall = 1;
    this.open = false;
    this.opened = 0; // connections that opened: more than one is a reconnection
    this.attempts = 0; // failed attempts since the last open
    this.onOpen = () => {};
    this.onClose = (reason, retryInMs) => {};
    this.onAdvertise = () => {};
  }

  connect() {
    // what the server announced belongs to one connection: a new one announces it again
    for (const map of [this.channels, this.readers, this.subscriptions, this.services, this.clientChannels]) {
      map.clear();
    }
    const ws = new WebSocket(this.url, [SUBPROTOCOL]);
    const client = new FoxgloveClient({ ws });
    this.client = client;
    const current = (handler) => (...args) => {
      if (this.client === client) handler(...args); // not of a connection given up
    };
    const opening = setTimeout(() => {
      if (this.client === client && !this.open) this.drop("no answer from the bridge");
    }, CONNECT_TIMEOUT_MS);
    client.on("open", current(() => {
      clearTimeout(opening);
      this.open = true;
      this.opened++;
      this.attempts = 0;
      this.onOpen();
    }));
    client.on("close", current(() => {
      clearTimeout(opening);
      this.#lost(this.open ? "the connection closed" : "the bridge cannot be reached");
    }));
    client.on("advertise", current((channels) => {
      for (const channel of channels) {
        this.channels.set(channel.topic, channel);
        if (this.handlers.has(channel.topic)) this.#subscribe(channel.topic);
      }
      this.onAdvertise(channels.map((c) => c.topic));
    }));
    client.on("unadvertise", current((ids) => {
      for (const [topic, channel] of this.channels) {
        if (ids.includes(channel.id)) {
          this.channels.delete(topic);
          this.readers.delete(topic);
        }
      }
    }));
    client.on("advertiseServices", current((services) => {
      for (const service of services) this.services.set(service.name, service);
    }));
    client.on("message", current(({ subscriptionId, data }) => {
      const topic = this.subscriptions.get(subscriptionId);
      const handler = topic && this.handlers.get(topic);
      if (handler) handler(data, performance.now());
    }));
    client.on("serviceCallResponse", current(({ callId, data }) => {
      const call = this.pending.get(callId);
      if (!call) return;
      this.pending.delete(callId);
      call.resolve(call.binary ? data : JSON.parse(decoder.decode(data)));
    }));
    client.on("serviceCallFailure", current(({ callId, message }) => {
      const call = this.pending.get(callId);
      if (!call) return;
      this.pending.delete(callId);
      call.reject(new Error(message));
    }));
  }

  /** Give the connection up (it answers no more: `reason`) and make it again. */
  drop(reason) {
    const old = this.client;
    this.client = null;
    try {
      old?.close();
    } catch {
      // closing a socket that never opened: nothing to close
    }
    this.#lost(reason);
  }

  #lost(reason) {
    this.open = false;
    this.client = null;
    for (const { reject } of this.pending.values()) reject(new Error(`connection lost: ${reason}`));
    this.pending.clear();
    const wait = Math.min(RETRY_MS * 2 ** this.attempts, RETRY_MAX_MS);
    this.attempts++;
    this.onClose(reason, wait);
    setTimeout(() => this.connect(), wait);
  }

  /** Call `handler(raw DataView, received at [ms])` for every message on `topic`. */
  listen(topic, handler) {
    this.handlers.set(topic, handler);
    if (this.channels.has(topic)) this.#subscribe(topic);
  }

  #subscribe(topic) {
    if (!this.client) return;
    for (const t of this.subscriptions.values()) if (t === topic) return;
    const id = this.client.subscribe(this.channels.get(topic).id);
    this.subscriptions.set(id, topic);
  }

  /** Subscribe to a topic again: the bridge sends its last message to a new subscription (what
   * a page that missed the topology in a burst of frames does). */
  resubscribe(topic) {
    for (const [id, t] of this.subscriptions) {
      if (t === topic) {
        this.client.unsubscribe(id);
        this.subscriptions.delete(id);
      }
    }
    if (this.channels.has(topic)) this.#subscribe(topic);
  }

  /** The messages of a `/its/ui/frames` reply (its layout: frames.py in the bridge), each a
   * DataView on a copy of the reply aligned as the bridge aligned it. */
  static unpackFrames(data) {
    const bytes = new Uint8Array(data.byteLength);
    bytes.set(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    const view = new DataView(bytes.buffer);
    const length = view.getUint32(0, true);
    const header = JSON.parse(decoder.decode(bytes.subarray(4, 4 + length)));
    let offset = 4 + length;
    const messages = header.messages.map(([topic, size]) => {
      const message = { topic, data: new DataView(bytes.buffer, offset, size) };
      offset += size + ((FRAMES_ALIGN - (size % FRAMES_ALIGN)) % FRAMES_ALIGN);
      return message;
    });
    return { sequence: header.sequence, messages };
  }

  /** The message decoded with its channel's ROS 2 definition. */
  decode(topic, data) {
    let reader = this.readers.get(topic);
    if (!reader) {
      const channel = this.channels.get(topic);
      reader = new MessageReader(parse(channel.schema, { ros2: true }));
      this.readers.set(topic, reader);
    }
    return reader.readMessage(data);
  }

  /** Call a service with a JSON request; resolves to the JSON response. */
  call(name, request = {}) {
    return this.#call(name, request, false);
  }

  /** Call a service with a JSON request; resolves to the response's bytes (a DataView). */
  callBinary(name, request = {}) {
    return this.#call(name, request, true);
  }

  #call(name, request, binary) {
    const service = this.services.get(name);
    if (!service) return Promise.reject(new Error(`the bridge offers no service ${name}`));
    const callId = this.nextCall++;
    return new Promise((resolve, reject) => {
      this.pending.set(callId, { resolve, reject, binary });
      this.client.sendServiceCallRequest({
        serviceId: service.id,
        callId,
        encoding: "json",
        data: encoder.encode(JSON.stringify(request)),
      });
    });
  }

  /** Publish a JSON message on a client channel (advertised on first use). */
  publish(topic, schemaName, message) {
    this.publishText(topic, schemaName, JSON.stringify(message));
  }

  publishText(topic, schemaName, text) {
    let id = this.clientChannels.get(topic);
    if (id === undefined) {
      id = this.client.advertise({ topic, encoding: "json", schemaName });
      this.clientChannels.set(topic, id);
    }
    this.client.sendMessage(id, encoder.encode(text));
  }
}
