#pragma once
// ZeroMQ plumbing shared by the actor and the learner: non-blocking send and receive, CurveZMQ
// keys read from files, and a ZAP handler that admits only the actors whose public keys are
// listed in an authorised-keys file.
//
// Key files hold one Z85 key (40 characters) each, as written by write_curve_keypair (the
// secret file with mode 0600); an authorised-keys file holds one public key per line ('#' starts
// a comment line; a key may be followed by a label).

#include <zmq.hpp>

#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider::fleet {

// CurveZMQ settings. Learner: its own key pair and the authorised actors' public keys. Actor: its
// own key pair and the learner's public key. All empty: plain TCP (loopback use).
struct CurveConfig {
  std::string public_key_file;
  std::string secret_key_file;
  std::string server_public_key_file;  // actor only
  std::string authorized_keys_file;    // learner only
  bool enabled() const { return !public_key_file.empty() || !secret_key_file.empty(); }
};

inline bool curve_available() { return zmq_has("curve") != 0; }

inline std::uint64_t steady_ns() {
  return std::uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}

inline std::uint64_t random_session() {
  std::random_device rd;
  const std::uint64_t s = (std::uint64_t(rd()) << 32) ^ rd() ^ steady_ns();
  return s ? s : 1;
}

namespace detail {
inline bool valid_z85_key(const std::string& k) {
  if (k.size() != 40) return false;
  std::uint8_t bin[32];
  return zmq_z85_decode(bin, k.c_str()) != nullptr;
}
}  // namespace detail

// Reads a Z85 key from `path`; throws std::runtime_error naming the file and what is wrong.
inline std::string read_curve_key(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("fleet: cannot open CurveZMQ key file '" + path + "'");
  std::string key;
  in >> key;
  if (!detail::valid_z85_key(key))
    throw std::runtime_error("fleet: CurveZMQ key file '" + path + "': expected one 40-character Z85 key, found " +
                             std::to_string(key.size()) + " characters");
  return key;
}

// Public keys of the authorised actors, one per line.
inline std::set<std::string> read_authorized_keys(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("fleet: cannot open authorised-keys file '" + path + "'");
  std::set<std::string> keys;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    // '#' is a Z85 character, so only a line whose first word starts with it is a comment.
    std::istringstream words(line);
    std::string key;
    if (!(words >> key) || key[0] == '#') continue;
    if (!detail::valid_z85_key(key))
      throw std::runtime_error("fleet: authorised-keys file '" + path + "' line " + std::to_string(n) +
                               ": expected a 40-character Z85 public key");
    keys.insert(key);
  }
  return keys;
}

// Writes a new key pair: the public key to `public_path`, the secret key to `secret_path` (0600).
inline void write_curve_keypair(const std::string& public_path, const std::string& secret_path) {
  if (!curve_available()) throw std::runtime_error("fleet: this libzmq was built without CURVE support");
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0) throw std::runtime_error(std::string("fleet: zmq_curve_keypair: ") + zmq_strerror(zmq_errno()));
  {
    std::ofstream out(public_path, std::ios::trunc);
    out << pub << "\n";
    if (!out) throw std::runtime_error("fleet: cannot write '" + public_path + "'");
  }
  const mode_t old = ::umask(077);
  std::ofstream out(secret_path, std::ios::trunc);
  ::umask(old);
  out << sec << "\n";
  if (!out) throw std::runtime_error("fleet: cannot write '" + secret_path + "'");
  ::chmod(secret_path.c_str(), 0600);
}

// Sends one frame without blocking; false when the peer's queue is full or the peer is unknown.
inline bool try_send(zmq::socket_t& s, zmq::message_t& m, bool more = false) {
  try {
    const auto r = s.send(m, more ? zmq::send_flags::sndmore | zmq::send_flags::dontwait : zmq::send_flags::dontwait);
    return r.has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() == EHOSTUNREACH || e.num() == EAGAIN) return false;
    throw;
  }
}

// Receives one frame without blocking; false when none is waiting.
inline bool try_recv(zmq::socket_t& s, zmq::message_t& m) { return s.recv(m, zmq::recv_flags::dontwait).has_value(); }

// Drains the remaining frames of a multipart message (a peer that sent more frames than expected).
inline int discard_more(zmq::socket_t& s) {
  int n = 0;
  zmq::message_t m;
  while (s.get(zmq::sockopt::rcvmore)) {
    if (!s.recv(m, zmq::recv_flags::none)) break;
    ++n;
  }
  return n;
}

// The ZAP handler of a CURVE learner: answers the handshake requests of its context, admitting a
// client only if its public key is in `authorized`. Runs in the learner's thread (poll()).
class ZapAuthenticator {
 public:
  ZapAuthenticator(zmq::context_t& ctx, std::set<std::string> authorized)
      : socket_(ctx, zmq::socket_type::rep), authorized_(std::move(authorized)) {
    socket_.set(zmq::sockopt::linger, 0);
    socket_.bind("inproc://zeromq.zap.01");
  }
  zmq::socket_t& socket() { return socket_; }

  // Answers every waiting request; returns how many.
  int poll() {
    int handled = 0;
    zmq::message_t frame;
    while (try_recv(socket_, frame)) {
      std::vector<std::string> parts{frame.to_string()};
      while (socket_.get(zmq::sockopt::rcvmore)) {
        if (!socket_.recv(frame, zmq::recv_flags::none)) break;
        parts.push_back(frame.to_string());
      }
      // version, request id, domain, address, identity, mechanism, credentials...
      std::string status = "400", text = "malformed ZAP request";
      if (parts.size() >= 6 && parts[0] == "1.0") {
        if (parts[5] == "CURVE" && parts.size() >= 7 && parts[6].size() == 32) {
          char z85[41];
          zmq_z85_encode(z85, reinterpret_cast<const std::uint8_t*>(parts[6].data()), 32);
          if (authorized_.count(z85)) {
            status = "200", text = "OK";
          } else {
            text = "public key not authorised";
          }
        } else {
          text = "mechanism " + parts[5] + " refused (CURVE required)";
        }
      }
      status == "200" ? ++accepted_ : ++denied_;
      const std::string version = "1.0", request_id = parts.size() > 1 ? parts[1] : "";
      const std::string reply[] = {version, request_id, status, text, status == "200" ? "actor" : "", ""};
      for (int i = 0; i < 6; ++i) {
        zmq::message_t m(reply[i].data(), reply[i].size());
        socket_.send(m, i < 5 ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
      ++handled;
    }
    return handled;
  }
  long long accepted() const { return accepted_; }
  long long denied() const { return denied_; }

 private:
  zmq::socket_t socket_;
  std::set<std::string> authorized_;
  long long accepted_ = 0, denied_ = 0;
};

}  // namespace cider::fleet
