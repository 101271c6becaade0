<?xml version="1.0" encoding="UTF-8"?>
<!-- The Java side of jointppo: the Agent API over the native library (crates/jointppo-jni),
     the Gym-microRTS environment, a training main, an evaluation main and JointPPOBot.
     microrts.jar and Coac.jar are in no Maven repository: they come from .deps/microrts/
     (scripts/setup), microrts.jar first because Coac.jar bundles older engine classes. -->
<project xmlns="http://maven.apache.org/POM/4.0.0"
         xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
         xsi:schemaLocation="http://maven.apache.org/POM/4.0.0 http://maven.apache.org/xsd/maven-4.0.0.xsd">
  <modelVersion>4.0.0</modelVersion>
  <groupId>jointppo</groupId>
  <artifactId>jointppo-java</artifactId>
  <version>0.1.0</version>
  <name>jointppo Java API and microRTS bots</name>

  <properties>
    <maven.compiler.release>17</maven.compiler.release>
    <project.build.sourceEncoding>UTF-8</project.build.sourceEncoding>
    <repo.root>${project.basedir}/..</repo.root>
    <microrts.home>${repo.root}/.deps/microrts</microrts.home>
    <!-- Where the tests load the native library from; cargo build -release puts it here. -->
    <jointppo.library.path>${repo.root}/target/release/libjointppo_jni.so</jointppo.library.path>
  </properties>

  <dependencyManagement>
    <dependencies>
      <dependency>
        <groupId>org.junit</groupId>
        <artifactId>junit-bom</artifactId>
        <version>5.14.5</version>
        <type>pom</type>
        <scope>import</scope>
      </dependency>
    </dependencies>
  </dependencyManagement>

  <dependencies>
    <!-- Before microrts.jar, which bundles old copies of gson and JUnit 5: the class path's
         first copy of a class wins. -->
    <dependency>
      <groupId>com.google.code.gson</groupId>
      <artifactId>gson</artifactId>
      <version>2.13.2</version>
    </dependency>
    <dependency>
      <groupId>org.junit.jupiter</groupId>
      <artifactId>junit-jupiter</artifactId>
      <scope>test</scope>
    </dependency>
    <dependency>
      <groupId>org.junit.platform</groupId>
      <artifactId>junit-platform-launcher</artifactId>
      <scope>test</scope>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>microrts</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/microrts.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>coac</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/Coac.jar</systemPath>
    </dependency>
    <!-- The other competition bots of the gym-microrts 0.3.2 sdist, built by class name (Opponent). -->
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>droplet</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/Droplet.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>grojoa3n</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/GRojoA3N.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>izanagi</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/Izanagi.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>mixedbot</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/MixedBot.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>rojobot</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/RojoBot.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>tiamatbot</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/TiamatBot.jar</systemPath>
    </dependency>
    <dependency>
      <groupId>org.microrts</groupId>
      <artifactId>umsbot</artifactId>
      <version>gym-microrts-0.3.2</version>
      <scope>system</scope>
      <systemPath>${microrts.home}/UMSBot.jar</systemPath>
    </dependency>
  </dependencies>

  <build>
    <resources>
      <!-- The paper's microRTS preset, shared with the CLI. -->
      <resource>
        <directory>${repo.root}/configs</directory>
        <includes><include>paper-microrts.toml</include></includes>
      </resource>
    </resources>
    <plugins>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-resources-plugin</artifactId>
        <version>3.3.1</version>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-compiler-plugin</artifactId>
        <version>3.13.0</version>
        <configuration>
          <compilerArgs><arg>-Xlint:all,-serial,-options</arg></compilerArgs>
        </configuration>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-surefire-plugin</artifactId>
        <version>3.5.4</version>
        <configuration>
          <systemPropertyVariables>
            <jointppo.library.path>${jointppo.library.path}</jointppo.library.path>
            <jointppo.microrts.home>${microrts.home}</jointppo.microrts.home>
            <jointppo.models>${repo.root}/models</jointppo.models>
            <java.awt.headless>true</java.awt.headless>
          </systemPropertyVariables>
          <!-- libtorch's OpenMP and the JVM share the cores: without these, training slows ~10x. -->
          <environmentVariables>
            <OMP_NUM_THREADS>1</OMP_NUM_THREADS>
            <OMP_WAIT_POLICY>PASSIVE</OMP_WAIT_POLICY>
          </environmentVariables>
          <argLine>-Xmx2g</argLine>
        </configuration>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-jar-plugin</artifactId>
        <version>3.4.2</version>
      </plugin>
      <plugin>
        <!-- Writes target/classpath.txt for java/run (the mains outside Maven). -->
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-dependency-plugin</artifactId>
        <version>3.8.1</version>
        <executions>
          <execution>
            <id>classpath</id>
            <phase>generate-resources</phase>
            <goals><goal>build-classpath</goal></goals>
            <configuration>
              <outputFile>${project.build.directory}/classpath.txt</outputFile>
              <includeScope>compile</includeScope>
            </configuration>
          </execution>
        </executions>
      </plugin>
    </plugins>
  </build>
</project>
