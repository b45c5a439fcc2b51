// A socket the server could not bind (issue 12.15a): which one (UDP for the robots, HTTP
// for the API and dashboard), the address and port, the system's reason and its likely
// cause, in one line. testbed-server prints it and exits 1.
#pragma once

#include <boost/system/error_code.hpp>
#include <stdexcept>
#include <string>
#include <string_view>

namespace testbed::server {

// "cannot bind the UDP socket to 127.0.0.1:47800: Address already in use (probably another
// testbed-server: stop it, or give this one another --udp-port; 0 picks a free port)".
// `socket` is "UDP" or "HTTP"; `flag` the option that sets its port.
std::string bind_error_message(std::string_view socket, std::string_view flag,
                               const std::string& address, unsigned short port,
                               const boost::system::error_code& ec);

class BindError : public std::runtime_error {
 public:
  BindError(std::string_view socket, std::string_view flag, const std::string& address,
            unsigned short port, const boost::system::error_code& ec)
      : std::runtime_error(bind_error_message(socket, flag, address, port, ec)), code_(ec) {}
  const boost::system::error_code& code() const { return code_; }

 private:
  boost::system::error_code code_;
};

}  // namespace testbed::server
