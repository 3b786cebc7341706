#include "acquisition/aravis/gvcp_probe.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>

namespace blurmatch::acquisition::aravis {

bool gvcpAnswers(const std::string& ipv4, int timeoutMs, int tries) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(3956);  // GVCP
  if (inet_pton(AF_INET, ipv4.c_str(), &to.sin_addr) != 1) return false;
  int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  bool answered = false;
  for (int attempt = 0; attempt < tries && !answered; ++attempt) {
    // GVCP header: key 0x42, flags 0x01 (ack wanted), command READREG (0x0080),
    // payload length 4, request id; payload: register address 0x0000 (Version).
    uint16_t reqId = static_cast<uint16_t>(0x7000 + attempt);
    unsigned char cmd[12] = {0x42, 0x01, 0x00, 0x80, 0x00, 0x04,
                             static_cast<unsigned char>(reqId >> 8), static_cast<unsigned char>(reqId & 0xff),
                             0, 0, 0, 0};
    if (::sendto(fd, cmd, sizeof cmd, 0, reinterpret_cast<sockaddr*>(&to), sizeof to) != sizeof cmd) break;
    pollfd p{fd, POLLIN, 0};
    while (::poll(&p, 1, timeoutMs) > 0) {
      unsigned char ack[64];
      ssize_t n = ::recv(fd, ack, sizeof ack, 0);
      // Ack: status(2) answer(2)=0x0081 length(2) ack id(2) value(4).
      if (n >= 8 && ack[2] == 0x00 && ack[3] == 0x81 && ack[6] == (reqId >> 8) && ack[7] == (reqId & 0xff)) {
        answered = true;
        break;
      }
      if (n < 0) break;
    }
  }
  ::close(fd);
  return answered;
}

}  // namespace blurmatch::acquisition::aravis
