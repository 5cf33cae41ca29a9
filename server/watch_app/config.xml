<?xml version="1.0" encoding="UTF-8"?>
<!-- WristPilot watch companion as a Tizen wearable web app: the widget manifest that
     turns this folder into an (unsigned) .wgt. The page itself is index.html; config.js
     is rewritten by the packaging command with the server's URL. -->
<widget xmlns="http://www.w3.org/ns/widgets" xmlns:tizen="http://tizen.org/ns/widgets"
        id="http://wristpilot.invalid/WristPilot" version="1.0.0" viewmodes="maximized">
    <tizen:application id="wristpilt0.WristPilot" package="wristpilt0" required_version="2.3.2"/>
    <content src="index.html"/>
    <icon src="icon.png"/>
    <name>WristPilot</name>
    <description>Drive a mobile robot with wrist motion: streams the watch's motion sensors to a WristPilot server.</description>
    <feature name="http://tizen.org/feature/screen.size.all"/>
    <tizen:profile name="wearable"/>
    <access origin="*" subdomains="true"/>
    <tizen:privilege name="http://tizen.org/privilege/internet"/>
    <tizen:privilege name="http://tizen.org/privilege/power"/>
    <tizen:setting background-support="disable" encryption="disable" hwkey-event="enable"/>
</widget>
